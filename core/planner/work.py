"""Queued work and the workers that run it: claim, heartbeat, finish, and recovery of lost jobs.

A child (``candidates`` row) and a final training (``final_models`` row) are both *work*:
``queued → running`` when a worker claims it under the job id the row names, refreshed
by heartbeats while it trains, then finished exactly once. Every change is a conditional
UPDATE that names the job, so a job that runs twice, or a stale job whose row was
re-queued under a new job id, changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import ColumnElement, delete, exists, func, select, update
from sqlalchemy.orm import InstrumentedAttribute, Session

from core.artifacts import sha256_hex
from core.db.models import Candidate, Dataset, FinalArtifact, FinalModel, Generation, Run, Search, result_columns
from core.db.types import utcnow
from core.jobs import MAX_ATTEMPTS, EpochProgress, Job, JobKind, Liveness, StaleJob, TrainingTask, job_id_for
from core.planner.generations import settle_generation
from core.planner.measurements import queue_measurements, waiting_measurements
from core.planner.pruning import prune_decision, pruned_columns
from core.planner.rungs import child_inputs, store_checkpoint, trained_columns
from core.planner.runs import fail_run, mark_started, succeed_run
from core.planner.simulated import mark_simulated
from core.recipe import Recipe
from core.results import EvaluationResult, Failure, FinalOutcome, FinalTrainingResult, TrainingOutcome
from core.states import ACTIVE, CandidateStatus, FinalStatus, SearchStatus
from core.transitions import transition, updated
from search_space.genome import Genome


@dataclass(frozen=True, slots=True)
class _WorkTable:
    """The rows one kind of job works on: the table, the column the job's target id matches, two of its states."""

    model: type[Candidate] | type[FinalModel]
    key: InstrumentedAttribute[int]
    queued: StrEnum
    running: StrEnum


_TABLES: dict[JobKind, _WorkTable] = {
    JobKind.TRAIN: _WorkTable(Candidate, Candidate.id, CandidateStatus.QUEUED, CandidateStatus.RUNNING),
    JobKind.FINAL: _WorkTable(FinalModel, FinalModel.id, FinalStatus.QUEUED, FinalStatus.RUNNING),
}


def _owned_by(job: Job) -> list[ColumnElement[bool]]:
    """The row of ``job``, while it is running under that very job id."""
    table = _TABLES[job.kind]
    return [table.key == job.target_id, table.model.status == table.running, table.model.job_id == job.job_id]


# -- claiming -------------------------------------------------------------------------------
def claim(session: Session, job: Job, worker: str) -> TrainingTask | None:
    """queued → running for exactly one job; what to train, or ``None`` when the row is not this job's.

    The run and its search become ``running`` with their first claimed job.
    """
    table = _TABLES[job.kind]
    now = utcnow()
    won = transition(session, table.model, table.running, table.key == job.target_id,
                     table.model.job_id == job.job_id, sources=[table.queued], worker=worker, started_at=now,
                     heartbeat_at=now, progress_epoch=None, progress_loss=None)
    if not won:
        return None
    if job.kind is JobKind.TRAIN:
        candidate = session.get_one(Candidate, job.target_id)
    else:
        final = session.get_one(FinalModel, job.target_id)
        candidate = session.get_one(Candidate, final.candidate_id)
    mark_started(session, candidate.run_id)
    search = session.get_one(Search, candidate.search_id)
    return TrainingTask(
        job=job, search_id=search.id, run_id=candidate.run_id, genome=Genome.from_dict(candidate.genome),
        dataset=session.get_one(Dataset, search.dataset_id).spec(), recipe=Recipe.model_validate(search.recipe),
        dataset_snapshot=search.dataset_snapshot,
        **(child_inputs(session, search, candidate) if job.kind is JobKind.TRAIN else {"final_id": job.target_id}),
    )


# -- while it trains --------------------------------------------------------------------------
def beat(session: Session, job: Job, search_id: int, progress: EpochProgress | None = None) -> Liveness:
    """Refresh the row's heartbeat (and record the epoch and loss of ``progress``); whether the job should go on,
    and, after an epoch of a ``prune`` search's child, whether it should stop there (:mod:`core.planner.pruning`)."""
    values: dict[str, Any] = {"heartbeat_at": utcnow()}
    if progress is not None:
        values |= {"progress_epoch": progress.epoch, "progress_loss": float(progress.loss)}
    owned = bool(updated(session, update(_TABLES[job.kind].model).where(*_owned_by(job)).values(**values)))
    cancelled = session.scalar(select(Search.status).where(Search.id == search_id)) == SearchStatus.CANCELLED
    pruned = prune_decision(session, job, progress) if owned and not cancelled and progress is not None else None
    return Liveness(owned=owned, cancelled=cancelled, prune_reason=pruned)


# -- finishing --------------------------------------------------------------------------------
def finish_candidate(session: Session, job: Job, outcome: TrainingOutcome) -> list[Job]:
    """running → succeeded (a result) or failed (an error) for the job that owns the child; then the barrier.

    The one path by which a child ends after it was claimed: its worker reporting back,
    or the reconciler giving up on a worker that died. Returns the jobs of the next
    generation (or of the final training) when this child closed its generation.
    """
    candidate = session.get(Candidate, job.target_id)
    if candidate is None:
        return []
    generation = session.get_one(Generation, candidate.generation_id, with_for_update=True)
    values: dict[str, Any] = {"finished_at": utcnow(), "heartbeat_at": None}
    if isinstance(outcome, EvaluationResult):
        to = CandidateStatus.SUCCEEDED
        values |= {**result_columns(outcome), "error": None, **trained_columns(session, candidate, outcome.epochs_run),
                   **pruned_columns(outcome)}
        if outcome.inherited is not None:
            values["inherited"] = outcome.inherited
    else:
        to, values["error"] = CandidateStatus.FAILED, outcome.error
    if not transition(session, Candidate, to, *_owned_by(job), **values):
        return []
    if isinstance(outcome, EvaluationResult) and outcome.checkpoint is not None:
        store_checkpoint(session, candidate.id, outcome.epochs_run, outcome.checkpoint)
    if isinstance(outcome, EvaluationResult) and outcome.simulated:
        mark_simulated(session, candidate.search_id)
    session.expire_all()
    return settle_generation(session, generation)


def finish_final(session: Session, job: Job, outcome: FinalOutcome) -> list[Job]:
    """running → succeeded (metrics and artifacts) or failed for the job that owns it; then its run settles.

    The run ends once none of its final trainings is queued or running (a threshold run has one): ``succeeded``
    when every one succeeded, else ``failed`` naming the failed ones.
    """
    run_id = session.scalar(select(FinalModel.run_id).where(FinalModel.id == job.target_id))
    if run_id is None:
        return []
    run = session.get_one(Run, run_id, with_for_update=True)  # the run's finals settle it one at a time
    search = session.get_one(Search, run.search_id, with_for_update=True)
    values: dict[str, Any] = {"finished_at": utcnow(), "heartbeat_at": None}
    if isinstance(outcome, FinalTrainingResult):
        to = FinalStatus.SUCCEEDED
        values |= {"error": None, "metrics": outcome.metrics}
    else:
        to, values["error"] = FinalStatus.FAILED, outcome.error
    if not transition(session, FinalModel, to, *_owned_by(job), **values) or run.status not in ACTIVE:
        return []
    jobs: list[Job] = []
    final = session.get_one(FinalModel, job.target_id)
    if isinstance(outcome, FinalTrainingResult):
        _store_artifacts(session, final.id, outcome)
        jobs = queue_measurements(session, search, run, final)
    _settle_finals(session, search, run)
    return jobs


def _settle_finals(session: Session, search: Search, run: Run) -> None:
    """The run succeeds or fails once every one of its final trainings has ended."""
    session.flush()
    if _finals_pending(session, run.id):
        return
    finals = session.scalars(select(FinalModel).where(FinalModel.run_id == run.id).order_by(FinalModel.id)).all()
    failed = [f for f in finals if f.status != FinalStatus.SUCCEEDED]
    if not failed:
        succeed_run(session, search, run)
    elif len(finals) == 1:
        fail_run(session, search, run, f"final training: {failed[0].error}")
    else:
        fail_run(session, search, run, "final training: " + "; ".join(
            f"of candidate {f.candidate_id}: {f.error}" for f in failed)[:2000])


def _store_artifacts(session: Session, final_id: int, outcome: FinalTrainingResult) -> None:
    """The final model's files, in the same transaction as its success (any earlier attempt's replaced)."""
    session.execute(delete(FinalArtifact).where(FinalArtifact.final_model_id == final_id))
    session.add_all(FinalArtifact(final_model_id=final_id, kind=kind, size_bytes=len(content),
                                  sha256=sha256_hex(content), content=content)
                    for kind, content in sorted(outcome.artifacts.items()))


def fail_job(session: Session, job: Job, reason: str) -> list[Job]:
    """``job``'s outcome could not be recorded (that transaction failed): the job's row and its run fail.

    The row is marked ``failed`` with ``reason`` without settling its generation (settling is
    what failed), and the run stops with the same reason; the search goes on with its other
    runs. A final training of a run whose other final trainings go on leaves the run to the last
    of them to settle. Nothing when the row is no longer the job's.
    """
    table = _TABLES[job.kind]
    failed = CandidateStatus.FAILED if job.kind is JobKind.TRAIN else FinalStatus.FAILED
    if not transition(session, table.model, failed, *_owned_by(job), error=reason, finished_at=utcnow(),
                      heartbeat_at=None):
        return []
    run_id = (session.get_one(FinalModel, job.target_id).run_id if job.kind is JobKind.FINAL
              else session.get_one(Candidate, job.target_id).run_id)
    run = session.get_one(Run, run_id, with_for_update=True)
    if job.kind is JobKind.FINAL and _finals_pending(session, run_id):
        return []  # the run's other final trainings go on; the last to end settles it, naming this one
    if run.status in ACTIVE:
        fail_run(session, session.get_one(Search, run.search_id), run, reason)
    return []


def _finals_pending(session: Session, run_id: int) -> bool:
    """Whether a final training of the run is still queued or running."""
    return session.scalar(select(exists().where(
        FinalModel.run_id == run_id, FinalModel.status.in_((FinalStatus.QUEUED, FinalStatus.RUNNING))))) or False


def finish(session: Session, job: Job, outcome: TrainingOutcome | FinalOutcome) -> list[Job]:
    """:func:`finish_candidate` or :func:`finish_final`, by the job's kind."""
    if job.kind is JobKind.TRAIN:
        if isinstance(outcome, FinalTrainingResult):
            raise TypeError(f"{job.job_id}: a child's outcome is an EvaluationResult or a Failure")
        return finish_candidate(session, job, outcome)
    if isinstance(outcome, EvaluationResult):
        raise TypeError(f"{job.job_id}: a final training's outcome is a FinalTrainingResult or a Failure")
    return finish_final(session, job, outcome)


# -- recovery (the reconciler decides when) ---------------------------------------------------
def unstarted_searches(session: Session, created_before: datetime) -> list[int]:
    """Searches committed but never started (the API died between its commit and the start)."""
    no_generation = ~exists().where(Generation.run_id == Run.id)
    return list(session.scalars(
        select(Search.id).join(Run, Run.search_id == Search.id)
        .where(Search.status == SearchStatus.QUEUED, no_generation, Search.created_at < created_before)
        .distinct()
    ))


def waiting_jobs(session: Session, queued_before: datetime) -> list[Job]:
    """The jobs of queued rows (of active searches) that have waited since before ``queued_before``.

    A row's wait starts when it is created or re-queued (``heartbeat_at`` is set then).
    """
    children = session.execute(
        select(Candidate.id, Candidate.job_id).join(Search, Search.id == Candidate.search_id)
        .where(Candidate.status == CandidateStatus.QUEUED, Search.status.in_(ACTIVE),
               func.coalesce(Candidate.heartbeat_at, Candidate.created_at) < queued_before)
    ).all()
    finals = session.execute(
        select(FinalModel.id, FinalModel.job_id)
        .where(FinalModel.status == FinalStatus.QUEUED,
               func.coalesce(FinalModel.heartbeat_at, FinalModel.created_at) < queued_before)
    ).all()
    return ([Job(JobKind.TRAIN, cid, job_id) for cid, job_id in children if job_id]
            + [Job(JobKind.FINAL, fid, job_id) for fid, job_id in finals if job_id]
            + waiting_measurements(session, queued_before))


def stale_jobs(session: Session, heartbeat_before: datetime) -> list[StaleJob]:
    """Running jobs whose last heartbeat is older than ``heartbeat_before``: their worker is presumed dead."""
    children = session.execute(
        select(Candidate.id, Candidate.job_id, Candidate.attempts, Candidate.worker, Candidate.search_id)
        .where(Candidate.status == CandidateStatus.RUNNING, Candidate.heartbeat_at < heartbeat_before)
    ).all()
    finals = session.execute(
        select(FinalModel.id, FinalModel.job_id, FinalModel.attempts, FinalModel.worker, Run.search_id)
        .join(Run, Run.id == FinalModel.run_id)
        .where(FinalModel.status == FinalStatus.RUNNING, FinalModel.heartbeat_at < heartbeat_before)
    ).all()
    return ([StaleJob(Job(JobKind.TRAIN, target, job_id), attempts, worker, search_id)
             for target, job_id, attempts, worker, search_id in children if job_id]
            + [StaleJob(Job(JobKind.FINAL, target, job_id), attempts, worker, search_id)
               for target, job_id, attempts, worker, search_id in finals if job_id])


def gives_up(stale: StaleJob) -> bool:
    """Whether the retry of ``stale`` would exceed :data:`~core.jobs.MAX_ATTEMPTS` (it is recorded failed instead)."""
    return stale.attempts + 1 >= MAX_ATTEMPTS


def retry_stale(session: Session, stale: StaleJob) -> list[Job]:
    """A dead worker's job: back to ``queued`` under a new job id, or, once it has used up its attempts,
    finished as failed with the reason (and its generation or run goes on).
    """
    lost = (f"worker {stale.worker or '?'} stopped sending heartbeats "
            f"(attempt {stale.attempts + 1} of {MAX_ATTEMPTS})")
    if gives_up(stale):
        return finish(session, stale.job, Failure(f"gave up: {lost}"))
    kind, target = stale.job.kind, stale.job.target_id
    rung = (session.scalar(select(Candidate.rung).where(Candidate.id == target)) or 0) if kind is JobKind.TRAIN else 0
    retry = Job(kind, target, job_id_for(kind, target, stale.attempts + 1, rung=rung))
    table = _TABLES[kind]
    won = transition(session, table.model, table.queued, *_owned_by(stale.job), sources=[table.running],
                     attempts=stale.attempts + 1, job_id=retry.job_id, worker=None, started_at=None,
                     progress_epoch=None, progress_loss=None, error=lost, heartbeat_at=utcnow())
    return [retry] if won else []
