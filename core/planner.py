"""The evolutionary loop's state transitions, each inside the caller's transaction.

Every function here takes an open :class:`~sqlalchemy.orm.Session` whose transaction the
caller commits, and returns the :class:`Job` records to enqueue *after* that commit
(SQL is the truth; a job enqueued for a row that never committed would be an orphan,
and a row committed without its job is found by the reconciler).

The search itself (the paper, eq. 1–3) is pure: :func:`search_space.spawn_children`
proposes a generation, :func:`select_best` picks A_b; this module only records them.

Candidate states: ``queued → running → succeeded | failed``; ``rejected`` and
``cached`` rows are written final when their generation is spawned. A generation
closes when every slotted child is ``succeeded``, ``failed`` or ``cached``; the
finisher that closes it (decided under the generation's row lock, with a conditional
update) selects A_b and spawns the next generation in the same transaction.
"""

from __future__ import annotations

import hashlib
import json
import random
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Literal, cast

from sqlalchemy import CursorResult, Update, func, select, update
from sqlalchemy.orm import Session

from core.db.models import Candidate, Dataset, DeviceProfileRow, FinalModel, Generation, Run, Search
from core.queueing import candidate_job_id, final_job_id
from search_space.cost import genome_cost
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.mutation import ChildGenerationError, Rejected, spawn_children
from search_space.space import SearchSpace, minimal_parent

SLOT_DONE = ("succeeded", "failed", "cached")
"""Statuses of a slotted child that count towards the generation barrier."""
RANKED = ("succeeded", "cached")
"""Statuses whose penalty takes part in selection."""
SEARCH_ACTIVE = ("queued", "running")
RUN_ACTIVE = ("queued", "running")


def utcnow() -> datetime:
    return datetime.now(UTC)


def updated(session: Session, statement: Update) -> int:
    """Execute a conditional UPDATE; the number of rows it changed (0: someone else won)."""
    result = session.execute(statement.execution_options(synchronize_session=False))
    return int(cast(CursorResult[Any], result).rowcount)


@dataclass(frozen=True, slots=True)
class Job:
    kind: Literal["train", "final"]
    target_id: int
    job_id: str


# -- pure pieces -------------------------------------------------------------------------
def run_rng(seed: int, multiplier: float, generation: int) -> random.Random:
    """The mutation RNG of one generation of one run: reproducible from the search seed."""
    return random.Random(f"affnas/{seed}/{multiplier!r}/{generation}")


def cache_key(genome_hash: str, dataset: dict[str, Any], recipe: dict[str, Any]) -> str:
    """Same genome, dataset (name, kind, path, options), recipe (seed included) → same training result."""
    payload = json.dumps({"genome": genome_hash, "dataset": dataset, "recipe": recipe}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def select_best(candidates: Sequence[Candidate]) -> Candidate | None:
    """A_b = argmin P_f over the ranked children (ties: the lower slot, then id)."""
    ranked = [c for c in candidates if c.status in RANKED and c.penalty is not None]
    if not ranked:
        return None
    return min(ranked, key=lambda c: (c.penalty, c.slot if c.slot is not None else 1 << 30, c.id))


def device_of(row: DeviceProfileRow) -> DeviceProfile:
    return DeviceProfile(
        name=row.name,
        seconds_per_mflop=row.seconds_per_mflop,
        intercept_s=row.intercept_s,
        sram_bytes=row.sram_bytes,
        flash_bytes=row.flash_bytes,
    )


def training_recipe(search: Search) -> dict[str, Any]:
    """The recipe a child trains with (what the dedup cache key covers)."""
    recipe = dict(search.recipe)
    recipe.setdefault("epochs", search.epochs)
    recipe.setdefault("seed", search.seed)
    recipe.pop("final_epochs", None)
    return recipe


# -- starting -----------------------------------------------------------------------------
def start_search(session: Session, search_id: int) -> list[Job]:
    """Spawn generation 1 of every run that has none yet (idempotent)."""
    search = session.get(Search, search_id, with_for_update=True)
    if search is None or search.status not in SEARCH_ACTIVE:
        return []
    jobs: list[Job] = []
    runs = session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).all()
    space = SearchSpace.from_overrides(search.search_space)
    for run in runs:
        has_generation = session.scalar(select(func.count()).select_from(Generation).where(Generation.run_id == run.id))
        if run.status in RUN_ACTIVE and not has_generation:
            jobs += _advance(session, search, run, 1, minimal_parent(space), None)
    return jobs


def _advance(
    session: Session, search: Search, run: Run, index: int, parent: Genome, parent_id: int | None
) -> list[Job]:
    """Spawn generation ``index``; while a generation needs no training (all cached) close it and go on."""
    while True:
        spawned = _spawn_generation(session, search, run, index, parent, parent_id)
        if spawned is None:
            return []
        generation, jobs = spawned
        if jobs:
            return jobs
        outcome = _close_generation(session, search, run, generation)
        if outcome is None:
            return []
        parent, parent_id, index = outcome
        if index > search.generations:
            return _start_final(session, search, run)


def _spawn_generation(
    session: Session, search: Search, run: Run, index: int, parent: Genome, parent_id: int | None
) -> tuple[Generation, list[Job]] | None:
    space = SearchSpace.from_overrides(search.search_space)
    device = device_of(session.get_one(DeviceProfileRow, search.device_id))
    rng = run_rng(search.seed, run.multiplier, index)
    now = utcnow()
    try:
        offspring = spawn_children(parent, space, search.children, run.flops_threshold, rng)
    except ChildGenerationError as exc:
        # Record what was tried, in a generation that closes at once, then say why the run stops.
        generation = Generation(run_id=run.id, index=index, parent_candidate_id=parent_id, status="closed",
                                attempts=exc.attempts, created_at=now, closed_at=now)
        session.add(generation)
        session.flush()
        _add_rejected(session, search, run, generation, exc.rejected, device, now)
        _fail_run(session, search, run, f"generation {index}: {exc}")
        return None
    generation = Generation(
        run_id=run.id, index=index, parent_candidate_id=parent_id, status="open", attempts=offspring.attempts,
        created_at=now,
    )
    session.add(generation)
    session.flush()
    _add_rejected(session, search, run, generation, offspring.rejected, device, now)
    recipe = training_recipe(search)
    dataset_row = session.get_one(Dataset, search.dataset_id)
    dataset = {"name": dataset_row.name, "kind": dataset_row.kind, "path": dataset_row.path,
               "options": dataset_row.options}
    queued: list[Candidate] = []
    for slot, child in enumerate(offspring.children):
        key = cache_key(child.genome.hash(), dataset, recipe)
        row = _candidate_row(search, run, generation, slot, child.genome, child.action, device, now,
                             status="queued", cache_key=key)
        source = session.scalars(
            select(Candidate)
            .where(Candidate.cache_key == key, Candidate.status == "succeeded")
            .order_by(Candidate.id)
            .limit(1)
        ).first()
        if source is not None:
            _copy_result(source, row)
            row.status = "cached"
            row.cached_from_id = source.id
            row.finished_at = now
        else:
            queued.append(row)
        session.add(row)
    session.flush()
    for row in queued:
        row.job_id = candidate_job_id(row.id, row.attempts)
    return generation, [Job("train", row.id, row.job_id) for row in queued if row.job_id]


def _add_rejected(
    session: Session, search: Search, run: Run, generation: Generation, rejected: Sequence[Rejected],
    device: DeviceProfile, now: datetime,
) -> None:
    """Over-threshold children: recorded with their Flops and the reason, never trained."""
    for r in rejected:
        session.add(_candidate_row(
            search, run, generation, None, r.genome, r.action, device, now, status="rejected",
            rejection_reason=f"{r.reason}: {r.flops} > {run.flops_threshold} flops",
        ))


def _candidate_row(
    search: Search, run: Run, generation: Generation, slot: int | None, genome: Genome, mutation: str,
    device: DeviceProfile, now: datetime, **fields: Any,
) -> Candidate:
    cost = genome_cost(genome)
    return Candidate(
        search_id=search.id, run_id=run.id, generation_id=generation.id, generation=generation.index, slot=slot,
        genome=genome.to_dict(), canonical=genome.canonical(), hash=genome.hash(), mutation=mutation,
        flops=cost.flops, params=cost.params, predicted_latency_s=device.predicted_latency_s(cost.flops),
        flash_bytes=cost.flash_bytes, peak_ram_bytes=cost.peak_ram_bytes, fits_device=device.fits(cost),
        attempts=0, created_at=now, **fields,
    )


RESULT_FIELDS = (
    "val_acc_background", "val_acc_grasp", "val_acc_dont_grasp", "val_acc_mean", "val_miou", "val_loss",
    "penalty", "epochs_run", "train_seconds",
)


def _copy_result(source: Candidate, target: Candidate) -> None:
    for name in RESULT_FIELDS:
        setattr(target, name, getattr(source, name))


def result_fields(result: dict[str, Any]) -> dict[str, Any]:
    """Candidate columns from a worker's ``EvaluationResult.to_dict()``."""
    acc = result["val_accuracy"]
    return {
        "val_acc_background": acc["background"], "val_acc_grasp": acc["grasp"],
        "val_acc_dont_grasp": acc["dont_grasp"], "val_acc_mean": acc["mean"],
        "val_miou": result.get("val_miou"), "val_loss": result["val_loss"], "penalty": result["penalty"],
        "epochs_run": result["epochs_run"], "train_seconds": result["train_seconds"],
    }


# -- claiming and finishing a child ---------------------------------------------------------
def claim_candidate(session: Session, candidate_id: int, job_id: str | None, worker: str) -> Candidate | None:
    """queued → running for exactly one job; ``None`` when another job owns it or it is done."""
    if not _claim(session, Candidate, Candidate.id == candidate_id, job_id, worker,
                  progress_epoch=None, progress_loss=None):
        return None
    candidate = session.get_one(Candidate, candidate_id, populate_existing=True)
    _mark_started(session, candidate.run_id)
    return candidate


def _claim(session: Session, model: type[Candidate] | type[FinalModel], which: Any, job_id: str | None,
           worker: str, **values: Any) -> bool:
    """queued → running for the row ``which`` selects, if it still names ``job_id``; whether we won."""
    now = utcnow()
    conditions = [which, model.status == "queued"]
    if job_id is not None:
        conditions.append(model.job_id == job_id)
    return bool(updated(session, update(model).where(*conditions).values(
        status="running", worker=worker, started_at=now, heartbeat_at=now, **values)))


def _mark_started(session: Session, run_id: int) -> None:
    """The run and its search become ``running`` when a worker claims their first job."""
    now = utcnow()
    run = session.get_one(Run, run_id)
    if run.status == "queued":
        run.status = "running"
        run.started_at = now
    search = session.get_one(Search, run.search_id)
    if search.status == "queued":
        search.status = "running"
        search.started_at = now


def finish_candidate(
    session: Session, candidate_id: int, job_id: str | None, *, result: dict[str, Any] | None, error: str | None
) -> list[Job]:
    """running → succeeded (``result``) or failed (``error``) for the job that owns it; then the barrier.

    A stale job (the row was re-queued under a new job id, or already finished) writes nothing.
    """
    candidate = session.get(Candidate, candidate_id)
    if candidate is None:
        return []
    generation = session.get_one(Generation, candidate.generation_id, with_for_update=True)
    values: dict[str, Any] = {"finished_at": utcnow(), "heartbeat_at": None}
    if result is not None:
        values |= {"status": "succeeded", **result_fields(result), "error": None}
    else:
        values |= {"status": "failed", "error": error}
    conditions = [Candidate.id == candidate_id, Candidate.status == "running"]
    if job_id is not None:
        conditions.append(Candidate.job_id == job_id)
    won = updated(
        session, update(Candidate).where(*conditions).values(**values)
    )
    if not won:
        return []
    session.expire_all()
    return settle_generation(session, generation)


def fail_waiting_candidate(session: Session, candidate_id: int, error: str) -> list[Job]:
    """queued or running → failed without a worker (the reconciler giving up, or a cancel)."""
    candidate = session.get(Candidate, candidate_id)
    if candidate is None:
        return []
    generation = session.get_one(Generation, candidate.generation_id, with_for_update=True)
    won = updated(
        session, update(Candidate)
        .where(Candidate.id == candidate_id, Candidate.status.in_(("queued", "running")))
        .values(status="failed", error=error, finished_at=utcnow(), heartbeat_at=None)
    )
    if not won:
        return []
    session.expire_all()
    return settle_generation(session, generation)


def settle_generation(session: Session, generation: Generation) -> list[Job]:
    """Close ``generation`` if its last child is done, and move its run on. Caller holds the row lock."""
    search = session.get_one(Search, session.get_one(Run, generation.run_id).search_id)
    run = session.get_one(Run, generation.run_id)
    if search.status not in SEARCH_ACTIVE or run.status not in RUN_ACTIVE:
        return []
    pending = session.scalar(
        select(func.count()).select_from(Candidate).where(
            Candidate.generation_id == generation.id, Candidate.slot.is_not(None),
            Candidate.status.not_in(SLOT_DONE),
        )
    )
    if pending:
        return []
    outcome = _close_generation(session, search, run, generation)
    if outcome is None:
        return []
    parent, parent_id, index = outcome
    if index > search.generations:
        return _start_final(session, search, run)
    return _advance(session, search, run, index, parent, parent_id)


def _close_generation(
    session: Session, search: Search, run: Run, generation: Generation
) -> tuple[Genome, int, int] | None:
    """open → closed (conditional); selects A_b, updates the run's parent and best.

    Returns (new parent genome, its candidate id, next generation index), or ``None`` when
    the run cannot go on (every child failed; the run is then failed).
    """
    closed = updated(
        session, update(Generation).where(Generation.id == generation.id, Generation.status == "open")
        .values(status="closed", closed_at=utcnow())
    )
    if not closed:
        raise RuntimeError(f"generation {generation.id} was closed twice")  # the row lock prevents this
    children = session.scalars(
        select(Candidate).where(Candidate.generation_id == generation.id, Candidate.slot.is_not(None))
    ).all()
    best = select_best(children)
    if best is None:
        errors = "; ".join(sorted({c.error or c.status for c in children}))[:500]
        _fail_run(session, search, run, f"generation {generation.index}: every child failed ({errors})")
        return None
    updated(
        session, update(Generation).where(Generation.id == generation.id).values(selected_candidate_id=best.id)
    )
    run.generation = generation.index
    run.parent_candidate_id = best.id
    current_best = session.get(Candidate, run.best_candidate_id) if run.best_candidate_id else None
    if current_best is None or current_best.penalty is None or (best.penalty or 0.0) < current_best.penalty:
        run.best_candidate_id = best.id
    return Genome.from_dict(best.genome), best.id, generation.index + 1


def _fail_run(session: Session, search: Search, run: Run, reason: str) -> None:
    run.status = "failed"
    run.error = reason
    run.finished_at = utcnow()
    _settle_search(session, search)


def _settle_search(session: Session, search: Search) -> None:
    """Once every run has ended: ``succeeded`` if all did, else ``failed`` naming the failed runs.

    The other runs of a search go on when one fails: their thresholds' results still count.
    """
    session.flush()
    runs = session.scalars(select(Run).where(Run.search_id == search.id).order_by(Run.id)).all()
    if search.status not in SEARCH_ACTIVE or any(r.status in RUN_ACTIVE for r in runs):
        return
    failed = [r for r in runs if r.status == "failed"]
    search.finished_at = utcnow()
    if failed:
        search.status = "failed"
        search.status_reason = "; ".join(f"run {r.id} (multiplier {r.multiplier}): {r.error}" for r in failed)
    else:
        search.status = "succeeded"


# -- final training --------------------------------------------------------------------------
def _start_final(session: Session, search: Search, run: Run) -> list[Job]:
    existing = session.scalars(select(FinalModel).where(FinalModel.run_id == run.id)).first()
    if existing is not None:
        return []
    assert run.best_candidate_id is not None  # a closed generation always set it
    final = FinalModel(run_id=run.id, candidate_id=run.best_candidate_id, status="queued", attempts=0,
                       created_at=utcnow())
    session.add(final)
    session.flush()
    final.job_id = final_job_id(run.id, 0)
    return [Job("final", run.id, final.job_id)]


def claim_final(session: Session, run_id: int, job_id: str | None, worker: str) -> FinalModel | None:
    """queued → running for exactly one final-training job; ``None`` when another job owns it."""
    if not _claim(session, FinalModel, FinalModel.run_id == run_id, job_id, worker):
        return None
    _mark_started(session, run_id)
    return session.scalars(select(FinalModel).where(FinalModel.run_id == run_id).execution_options(
        populate_existing=True)).one()


def finish_final(
    session: Session, run_id: int, job_id: str | None, *, outcome: dict[str, Any] | None, error: str | None
) -> None:
    """running → succeeded (with metrics and artifact paths) or failed; then the run and the search."""
    run = session.get_one(Run, run_id, with_for_update=True)
    search = session.get_one(Search, run.search_id, with_for_update=True)
    now = utcnow()
    values: dict[str, Any] = {"finished_at": now, "heartbeat_at": None}
    if outcome is not None:
        values |= {"status": "succeeded", "error": None, **outcome}
    else:
        values |= {"status": "failed", "error": error}
    conditions = [FinalModel.run_id == run_id, FinalModel.status.in_(("queued", "running"))]
    if job_id is not None:
        conditions.append(FinalModel.job_id == job_id)
    won = updated(
        session, update(FinalModel).where(*conditions).values(**values)
    )
    if not won or run.status not in RUN_ACTIVE:
        return
    if outcome is None:
        _fail_run(session, search, run, f"final training: {error}")
        return
    run.status = "succeeded"
    run.finished_at = now
    _settle_search(session, search)


# -- cancelling -------------------------------------------------------------------------------
def cancel_search(session: Session, search_id: int, reason: str = "cancelled by request") -> list[str]:
    """Mark the search and its unfinished runs cancelled; withdraw queued rows. Returns their job ids.

    Running children stop at their next epoch (the worker sees the search status) and are
    recorded ``failed`` with the error ``cancelled``.
    """
    search = session.get(Search, search_id, with_for_update=True)
    if search is None or search.status not in SEARCH_ACTIVE:
        return []
    now = utcnow()
    search.status = "cancelled"
    search.status_reason = reason
    search.finished_at = now
    session.execute(
        update(Run).where(Run.search_id == search_id, Run.status.in_(RUN_ACTIVE))
        .values(status="cancelled", finished_at=now).execution_options(synchronize_session=False)
    )
    queued = session.scalars(
        select(Candidate).where(Candidate.search_id == search_id, Candidate.status == "queued")
    ).all()
    job_ids = [c.job_id for c in queued if c.job_id]
    session.execute(
        update(Candidate).where(Candidate.search_id == search_id, Candidate.status == "queued")
        .values(status="failed", error="cancelled before training", finished_at=now)
        .execution_options(synchronize_session=False)
    )
    finals = session.scalars(
        select(FinalModel).join(Run, FinalModel.run_id == Run.id)
        .where(Run.search_id == search_id, FinalModel.status == "queued")
    ).all()
    for final in finals:
        final.status = "cancelled"
        final.finished_at = now
        if final.job_id:
            job_ids.append(final.job_id)
    return job_ids
