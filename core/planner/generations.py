"""Generations: spawn N_c children, close the generation once they are done, select A_b, go on.

The search itself (the paper, eq. 1–3) is pure: the search's strategy proposes a generation
within the run's :class:`~search_space.constraints.Limits` (:func:`run_limits`),
:func:`select_best` picks A_b; this module only records them, every child with its
predicted arena and ``.tflite`` size at the search's precision, every rejected one with the
constraint it broke and both figures.
:func:`advance` is the one tail every path takes after a generation closed (or before the
first): spawn the next generation, close it at once while it needs no training (every
child cached), and after the last generation queue the run's final training.
"""

from __future__ import annotations

import hashlib
import json
import random
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from core.db.models import RESULT_COLUMNS, Candidate, Dataset, DeviceProfileRow, FinalModel, Generation, Run, Search
from core.db.types import utcnow
from core.jobs import Job, JobKind, job_id_for
from core.planner.objectives import (
    candidate_objectives,
    contenders,
    objective_of,
    search_strategy,
    trained_candidates,
)
from core.planner.predicted import choose_children
from core.planner.rungs import drop_checkpoints, first_rung, next_rung
from core.planner.runs import fail_run
from core.planner.simulated import skip_final
from core.planner.starts import started_members
from core.recipe import Recipe
from core.simulated import reusable_by
from core.states import ACTIVE, BARRIER_DONE, RANKED, CandidateStatus, FinalStatus, GenerationStatus
from core.transitions import transition, updated
from search_space.constraints import Limits
from search_space.cost import genome_cost
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.mutation import ChildGenerationError, Offspring, Rejected
from search_space.objectives import Objective
from search_space.registry import resolve_parameters
from search_space.space import SearchSpace
from search_space.strategies import Member, Proposing

_NO_SLOT = 1 << 30


# -- pure pieces -------------------------------------------------------------------------
def run_rng(seed: int, multiplier: float, generation: int) -> random.Random:
    """The mutation RNG of one generation of one run: reproducible from the search seed."""
    return random.Random(f"affnas/{seed}/{multiplier!r}/{generation}")


def result_cache_key(genome_hash: str, dataset: dict[str, Any], child_training: dict[str, Any]) -> str:
    """The dedup key of a child: same genome, dataset (name, kind, path, options) and recipe → same result.

    ``child_training`` is :meth:`core.recipe.Recipe.child_training` (the seed included).
    """
    payload = json.dumps({"genome": genome_hash, "dataset": dataset, "recipe": child_training}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def select_best(candidates: Sequence[Candidate]) -> Candidate | None:
    """A_b = argmin P_f over the ranked, fully trained children (ties: the lower slot, then id)."""
    ranked = [c for c in candidates if c.status in RANKED and c.penalty is not None and c.fully_trained]
    if not ranked:
        return None
    return min(ranked, key=lambda c: (c.penalty, c.slot if c.slot is not None else _NO_SLOT, c.id))


def run_limits(search: Search, run: Run, device: DeviceProfile) -> Limits:
    """What the children of ``run`` are judged by: its threshold, ``device``'s memories, the search's precision and
    constraints."""
    return Limits.on(device, run.flops_threshold, search.precision, search.constraints)


@dataclass(frozen=True, slots=True)
class Selected:
    """What a closed generation hands to the next: the new parent and the index to spawn."""

    parent: Genome
    parent_id: int
    next_index: int


# -- the tail -----------------------------------------------------------------------------
def advance(session: Session, search: Search, run: Run, index: int, parent: Genome, parent_id: int | None) -> list[Job]:
    """Spawn generation ``index`` of ``run`` from ``parent`` and return its training jobs.

    A generation of only cached children closes at once and the next is spawned; after
    the last generation the run's final training is queued. A run that cannot go on is
    failed (with its reason) and nothing is returned.
    """
    while index <= search.generations:
        spawned = _spawn_generation(session, search, run, index, parent, parent_id)
        if spawned is None:
            return []
        generation, jobs = spawned
        if jobs:
            return jobs
        selected = _close_generation(session, search, run, generation)
        if selected is None:
            return []
        parent, parent_id, index = selected.parent, selected.parent_id, selected.next_index
    return [] if skip_final(session, search, run) else _queue_final(session, search, run)


def settle_generation(session: Session, generation: Generation) -> list[Job]:
    """Close ``generation`` if its last slotted child is done, then :func:`advance`. Caller holds the row lock."""
    run = session.get_one(Run, generation.run_id)
    search = session.get_one(Search, run.search_id)
    if search.status not in ACTIVE or run.status not in ACTIVE:
        return []
    pending = session.scalar(
        select(func.count()).select_from(Candidate).where(
            Candidate.generation_id == generation.id, Candidate.slot.is_not(None),
            Candidate.status.not_in(BARRIER_DONE),
        )
    )
    if pending:
        return []
    promoted = next_rung(session, search, generation)  # successive halving: the best go on, the rest stop here
    if promoted:
        return promoted
    selected = _close_generation(session, search, run, generation)
    if selected is None:
        return []
    return advance(session, search, run, selected.next_index, selected.parent, selected.parent_id)


# -- spawning -----------------------------------------------------------------------------
def _spawn_generation(
    session: Session, search: Search, run: Run, index: int, parent: Genome, parent_id: int | None
) -> tuple[Generation, list[Job]] | None:
    space = SearchSpace.from_overrides(search.search_space)
    device = session.get_one(DeviceProfileRow, search.device_id).profile()
    limits = run_limits(search, run, device)
    now = utcnow()
    one_parent = search_strategy(search).one_parent  # one parent for the whole generation (evolution)
    mutated_from = parent_id if one_parent else None
    try:
        chosen = choose_children(session, search, run, index, device, limits, lambda n: _propose(
            session, search, run, parent, space, limits, run_rng(search.seed, run.multiplier, index), device, n))
        offspring = chosen.offspring
    except ChildGenerationError as exc:
        # Record what was tried, in a generation that closes at once, then say why the run stops.
        generation = Generation(run_id=run.id, index=index, parent_candidate_id=mutated_from,
                                status=GenerationStatus.CLOSED, attempts=exc.attempts, created_at=now, closed_at=now)
        session.add(generation)
        session.flush()
        _add_rejected(session, search, run, generation, exc.rejected, device, limits, now, mutated_from)
        fail_run(session, search, run, f"generation {index}: {exc}")
        return None
    generation = Generation(run_id=run.id, index=index, parent_candidate_id=mutated_from,
                            status=GenerationStatus.OPEN, attempts=offspring.attempts, predictor=chosen.record,
                            created_at=now)
    session.add(generation)
    session.flush()
    _add_rejected(session, search, run, generation, offspring.rejected, device, limits, now, mutated_from)
    child_training = Recipe.model_validate(search.recipe).child_training()
    dataset = session.get_one(Dataset, search.dataset_id).spec().to_dict()
    parents = [child.parent_id if child.parent_id is not None else mutated_from for child in offspring.children]
    keys = _cache_keys(session, search, offspring, parents, dataset, child_training)
    sources = _trained_with(session, keys, search)
    queued: list[Candidate] = []
    rung_columns = first_rung(search)
    for slot, (child, key, parent_of) in enumerate(zip(offspring.children, keys, parents, strict=True)):
        source = sources.get(key)
        row = _candidate_row(search, run, generation, slot, child.genome, child.action, device, limits, now,
                             status=CandidateStatus.QUEUED if source is None else CandidateStatus.CACHED,
                             cache_key=key, parent_candidate_id=parent_of,
                             predicted_accuracy=chosen.predicted[slot], **rung_columns)
        if source is not None:
            for column in RESULT_COLUMNS:
                setattr(row, column, getattr(source, column))
            row.cached_from_id = source.id
            row.finished_at = now
            row.rung, row.epochs_target, row.fully_trained = None, source.epochs_target, True
            row.inherited = source.inherited
        else:
            queued.append(row)
        session.add(row)
    session.flush()
    jobs = [Job(JobKind.TRAIN, row.id, job_id_for(JobKind.TRAIN, row.id, 0)) for row in queued]
    for row, job in zip(queued, jobs, strict=True):
        row.job_id = job.job_id
    return generation, jobs


def _cache_keys(session: Session, search: Search, offspring: Offspring, parents: Sequence[int | None],
                dataset: dict[str, Any], child_training: dict[str, Any]) -> list[str]:
    """Each child's dedup key; under weight inheritance the result also depends on the parent's (by its key)."""
    if not search.inherit:
        return [result_cache_key(child.genome.hash(), dataset, child_training) for child in offspring.children]
    ids = {p for p in parents if p is not None}
    parent_keys = dict(session.execute(select(Candidate.id, Candidate.cache_key).where(Candidate.id.in_(ids))).all())
    return [result_cache_key(child.genome.hash(), dataset,
                             {**child_training, "inherit_from": parent_keys.get(parent) if parent else None})
            for child, parent in zip(offspring.children, parents, strict=True)]


def _trained_with(session: Session, keys: list[str], search: Search) -> dict[str, Candidate]:
    """For each dedup key, the first ``succeeded``, fully trained candidate under it that ``search`` may reuse (one
    query for a generation; a simulated result serves only a simulated search: :func:`core.simulated.reusable_by`).

    A halving child stopped at a lower rung is ``succeeded`` too, but its result is not the recipe's.
    """
    if not keys:
        return {}
    first = session.execute(
        select(Candidate.cache_key, func.min(Candidate.id))
        .where(Candidate.cache_key.in_(set(keys)), Candidate.status == CandidateStatus.SUCCEEDED,
               Candidate.fully_trained.is_(True), *reusable_by(search))
        .group_by(Candidate.cache_key)
    ).all()
    ids = {candidate_id: key for key, candidate_id in first if key is not None}
    if not ids:
        return {}
    rows = session.scalars(select(Candidate).where(Candidate.id.in_(ids))).all()
    return {ids[row.id]: row for row in rows}


def _add_rejected(
    session: Session, search: Search, run: Run, generation: Generation, rejected: Sequence[Rejected],
    device: DeviceProfile, limits: Limits, now: datetime, parent_id: int | None = None,
) -> None:
    """Children that broke a constraint: recorded with the constraint and both figures, never trained."""
    for r in rejected:
        session.add(_candidate_row(
            search, run, generation, None, r.genome, r.action, device, limits, now, status=CandidateStatus.REJECTED,
            rejection_reason=r.reason,
            parent_candidate_id=r.parent_id if r.parent_id is not None else parent_id,
        ))


@dataclass(frozen=True, slots=True)
class _History:
    """A run's history as its strategy asks for it (:class:`search_space.strategies.RunHistory`), queried on demand.

    ``objectives``: the device and precision a multi-objective strategy's members are judged on (their error,
    latency and arena, :func:`core.planner.objectives.candidate_objectives`); ``None``: the others', without.
    """

    session: Session
    run_id: int
    objectives: tuple[DeviceProfile, str] | None = None

    def members(self) -> list[Member]:
        ranked = trained_candidates(self.session, self.run_id)
        if self.objectives is None:
            return [Member(id=c.id, genome=Genome.from_dict(c.genome), penalty=float(c.penalty or 0.0), order=i)
                    for i, c in enumerate(ranked)]
        device, precision = self.objectives
        return [Member(id=c.id, genome=Genome.from_dict(c.genome), penalty=float(c.penalty or 0.0), order=i,
                       generation=c.generation, objectives=candidate_objectives(c, device, precision))
                for i, c in enumerate(ranked)]

    def seen(self) -> frozenset[str]:
        return frozenset(self.session.scalars(select(Candidate.canonical).where(Candidate.run_id == self.run_id)))


def _propose(session: Session, search: Search, run: Run, parent: Genome, space: SearchSpace, limits: Limits,
             rng: random.Random, device: DeviceProfile, children: int) -> Offspring:
    """``children`` children of the next generation as the search's strategy proposes them
    (:mod:`search_space.strategies`; its parameters' defaults are of the search's ``children``)."""
    strategy = search_strategy(search)
    params = resolve_parameters(strategy.parameters, search.strategy_params or {}, search.children)
    judged = (device, search.precision) if strategy.multi_objective else None
    return strategy.propose(Proposing(space=space, children=children, limits=limits, rng=rng,
                                      mutation=search.mutation_reach, params=params, parent=parent,
                                      history=_History(session, run.id, judged), start=search.start,
                                      initial=started_members(session, run)))


def _candidate_row(
    search: Search, run: Run, generation: Generation, slot: int | None, genome: Genome, mutation: str,
    device: DeviceProfile, limits: Limits, now: datetime, **fields: Any,
) -> Candidate:
    """A candidate row: its genome, its costs, and its predicted arena and file at the search's precision."""
    cost = genome_cost(genome)
    figures = limits.figures(genome, cost.flops)
    return Candidate(
        search_id=search.id, run_id=run.id, generation_id=generation.id, generation=generation.index, slot=slot,
        genome=genome.to_dict(), canonical=genome.canonical(), hash=genome.hash(), mutation=mutation,
        flops=cost.flops, params=cost.params, predicted_latency_s=device.predicted_latency_s(cost.flops),
        flash_bytes=cost.flash_bytes, peak_ram_bytes=cost.peak_ram_bytes,
        predicted_arena_bytes=figures.arena_bytes, predicted_tflite_bytes=figures.tflite_bytes,
        fits_device=limits.fits_device(figures),
        device_profile_id=search.device_id, flops_threshold=run.flops_threshold,
        attempts=0, created_at=now, **fields,
    )


# -- closing ------------------------------------------------------------------------------
def _close_generation(session: Session, search: Search, run: Run, generation: Generation) -> Selected | None:
    """open → closed (conditional); selects A_b, updates the run's parent and best.

    ``None`` when the run cannot go on (every child failed; the run is then failed).
    """
    closed = transition(session, Generation, GenerationStatus.CLOSED, Generation.id == generation.id,
                        closed_at=utcnow())
    if not closed:
        raise RuntimeError(f"generation {generation.id} was closed twice")  # the row lock prevents this
    children = session.scalars(
        select(Candidate).where(Candidate.generation_id == generation.id, Candidate.slot.is_not(None))
    ).all()
    objective = objective_of(search)
    device = session.get_one(DeviceProfileRow, search.device_id).profile()
    best = _first_ranked(objective, _ranked_children(children), device, search.precision)
    if best is None:
        errors = "; ".join(sorted({c.error or c.status for c in children if c.status not in RANKED}))[:500]
        stopped = sum(c.status in RANKED and not c.fully_trained for c in children)
        what = (f"no child was fully trained ({stopped} stopped at a lower rung; those that went on failed: "
                f"{errors})" if stopped else f"every child failed ({errors})")
        fail_run(session, search, run, f"generation {generation.index}: {what}")
        return None
    updated(session, update(Generation).where(Generation.id == generation.id).values(selected_candidate_id=best.id))
    drop_checkpoints(session, search, generation)
    run.generation = generation.index
    run.parent_candidate_id = best.id
    if objective.multi_objective:  # the best of the whole run so far: the first by rank, then crowding
        leader = _first_ranked(objective, trained_candidates(session, run.id), device, search.precision)
        run.best_candidate_id = leader.id if leader is not None else best.id
    else:
        current_best = session.get(Candidate, run.best_candidate_id) if run.best_candidate_id else None
        if current_best is None or current_best.penalty is None or (best.penalty or 0.0) < current_best.penalty:
            run.best_candidate_id = best.id
    return Selected(parent=Genome.from_dict(best.genome), parent_id=best.id, next_index=generation.index + 1)


def _ranked_children(children: Sequence[Candidate]) -> list[Candidate]:
    """The ranked, fully trained children of a generation, as :func:`select_best` takes them."""
    return [c for c in children if c.status in RANKED and c.penalty is not None and c.fully_trained]


def _first_ranked(objective: Objective, candidates: Sequence[Candidate], device: DeviceProfile,
                  precision: str) -> Candidate | None:
    """The first of ``candidates`` as ``objective`` ranks them (threshold: A_b of eq. 3, the lowest penalty; ties:
    the lower slot, then id), ``None`` for none."""
    if not candidates:
        return None
    by_id = {c.id: c for c in candidates}
    return by_id[objective.ranked(contenders(candidates, device, precision))[0]]


def _queue_final(session: Session, search: Search, run: Run) -> list[Job]:
    """Insert the run's final-training rows (once) on its objective's finalists, the best-ranked first; their jobs.

    Threshold: the one best candidate A*. Pareto: ``final_front`` members of the run's front spread along latency
    (:meth:`search_space.objectives.Objective.finalists`).
    """
    existing = session.scalars(select(FinalModel).where(FinalModel.run_id == run.id)).first()
    if existing is not None:
        return []
    if run.best_candidate_id is None:
        raise RuntimeError(f"run {run.id} finished its generations without a best candidate")  # a closed one sets it
    objective = objective_of(search)
    device = session.get_one(DeviceProfileRow, search.device_id).profile()
    field = contenders(trained_candidates(session, run.id), device, search.precision)
    params = resolve_parameters(objective.parameters, search.strategy_params or {}, search.children)
    position = {candidate_id: i for i, candidate_id in enumerate(objective.ranked(field))}
    chosen = sorted(objective.finalists(field, params), key=position.__getitem__)
    if not chosen:
        raise RuntimeError(f"run {run.id} finished its generations without a candidate to train in full")
    now = utcnow()
    finals = [FinalModel(run_id=run.id, candidate_id=candidate_id, status=FinalStatus.QUEUED, attempts=0,
                         created_at=now) for candidate_id in chosen]
    for final in finals:  # one at a time: the best-ranked gets the lowest id (the run's ``final``)
        session.add(final)
        session.flush()
    jobs = [Job(JobKind.FINAL, final.id, job_id_for(JobKind.FINAL, final.id, 0)) for final in finals]
    for final, job in zip(finals, jobs, strict=True):
        final.job_id = job.job_id
    return jobs
