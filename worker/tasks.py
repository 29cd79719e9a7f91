"""The RQ job functions. Arguments are ids; everything else is read from SQL.

``train_candidate(candidate_id)`` claims the row (``queued → running``), trains the
child exactly as ``affnas evaluate`` does, and hands the result to the orchestrator,
which writes it and moves the generation on in one transaction. A job that runs twice,
or a stale job whose row was re-queued under a new job id, claims nothing and writes
nothing. ``final_train(run_id)`` does the same for a run's best architecture.
"""

from __future__ import annotations

import logging
import threading
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session

from core import planner
from core.catalog import DatasetSpec
from core.db.models import Candidate, Dataset, FinalModel, Run, Search
from search_space.genome import Genome
from worker.context import WorkerContext, get_context

log = logging.getLogger(__name__)


def _current_job_id() -> str | None:
    from rq import get_current_job

    job = get_current_job()
    return job.id if job is not None else None


def _error_text(exc: BaseException) -> str:
    lines = traceback.format_exception_only(type(exc), exc)
    return "".join(lines).strip()[:2000]


class Heartbeat:
    """Refreshes a row's heartbeat every ``settings.heartbeat_s`` and records progress.

    ``lost`` turns true when the row is no longer ours (re-queued by the reconciler,
    or the search was cancelled): training stops at its next epoch.
    """

    def __init__(self, ctx: WorkerContext, model: type[Candidate] | type[FinalModel], key: Any, job_id: str | None,
                 search_id: int) -> None:
        self.ctx = ctx
        self.model = model
        self.key_column = model.id if model is Candidate else model.run_id
        self.key = key
        self.job_id = job_id
        self.search_id = search_id
        self.lost = False
        self.cancelled = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="affnas-heartbeat", daemon=True)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=self.ctx.settings.heartbeat_s * 2)

    def _touch(self, **values: Any) -> None:
        conditions = [self.key_column == self.key, self.model.status == "running"]
        if self.job_id is not None:
            conditions.append(self.model.job_id == self.job_id)
        with self.ctx.session_factory.begin() as session:
            owned = planner.updated(
                session, update(self.model).where(*conditions).values(heartbeat_at=planner.utcnow(), **values)
            )
            status = session.get_one(Search, self.search_id).status
        self.lost = self.lost or not owned
        self.cancelled = status == "cancelled"

    def _beat(self) -> None:
        while not self._stop.wait(self.ctx.settings.heartbeat_s):
            try:
                self._touch()
            except Exception:  # a missed beat is retried; the reconciler tolerates several
                log.exception("heartbeat failed")

    def progress(self, epoch: int, loss: float) -> None:
        self._touch(progress_epoch=epoch, progress_loss=float(loss))

    def should_stop(self) -> bool:
        return self.lost or self.cancelled


def _dataset_spec(session: Session, search: Search) -> DatasetSpec:
    row = session.get_one(Dataset, search.dataset_id)
    return DatasetSpec(name=row.name, kind=row.kind, path=Path(row.path) if row.path else None,
                       options=dict(row.options or {}))


def train_candidate(candidate_id: int) -> str:
    """Train one child of a generation and record its result (or its error)."""
    from worker.training import Recipe, TrainingCancelled, evaluate

    ctx = get_context()
    job_id = _current_job_id()
    with ctx.session_factory.begin() as session:
        candidate = planner.claim_candidate(session, candidate_id, job_id, ctx.worker_name)
        if candidate is None:
            return "not claimed: another job owns this candidate or it is finished"
        search = session.get_one(Search, candidate.search_id)
        genome = Genome.from_dict(candidate.genome)
        spec = _dataset_spec(session, search)
        recipe = Recipe.from_dict(planner.training_recipe(search))
        search_id = search.id
    heartbeat = Heartbeat(ctx, Candidate, candidate_id, job_id, search_id)
    try:
        with heartbeat:
            result = evaluate(genome, spec, recipe, cache_dir=ctx.settings.cache_dir, threads=ctx.threads,
                              progress=heartbeat.progress, should_stop=heartbeat.should_stop)
    except TrainingCancelled:
        if heartbeat.lost:
            return "stopped: the candidate was re-queued elsewhere"
        ctx.orchestrator.candidate_failed(candidate_id, job_id, "cancelled during training")
        return "cancelled"
    except Exception as exc:
        log.exception("candidate %d failed", candidate_id)
        ctx.orchestrator.candidate_failed(candidate_id, job_id, _error_text(exc))
        return "failed"
    ctx.orchestrator.candidate_succeeded(candidate_id, job_id, result.to_dict())
    return "succeeded"


def final_train(run_id: int) -> str:
    """Final training of a run's best architecture A*, its test metrics and artifacts."""
    from worker.final import final_train as train_final
    from worker.training import Recipe, TrainingCancelled

    ctx = get_context()
    job_id = _current_job_id()
    with ctx.session_factory.begin() as session:
        final = planner.claim_final(session, run_id, job_id, ctx.worker_name)
        if final is None:
            return "not claimed"
        run = session.get_one(Run, run_id)
        search = session.get_one(Search, run.search_id)
        best = session.get_one(Candidate, final.candidate_id)
        genome = Genome.from_dict(best.genome)
        spec = _dataset_spec(session, search)
        recipe = Recipe.from_dict(planner.training_recipe(search))
        max_epochs = int(search.recipe.get("final_epochs", 100))
        out_dir = ctx.settings.artifacts_dir / f"search-{search.id}" / f"run-{run_id}"
        search_id = search.id
    heartbeat = Heartbeat(ctx, FinalModel, run_id, job_id, search_id)
    finish: Callable[..., None] = ctx.orchestrator.final_finished
    try:
        with heartbeat:
            outcome = train_final(genome, spec, recipe, out_dir, cache_dir=ctx.settings.cache_dir,
                                  max_epochs=max_epochs, threads=ctx.threads, progress=heartbeat.progress,
                                  should_stop=heartbeat.should_stop)
    except TrainingCancelled:
        if not heartbeat.lost:
            finish(run_id, job_id, outcome=None, error="cancelled during final training")
        return "cancelled"
    except Exception as exc:
        log.exception("final training of run %d failed", run_id)
        finish(run_id, job_id, outcome=None, error=_error_text(exc))
        return "failed"
    finish(run_id, job_id, outcome={
        "metrics": outcome.metrics,
        "weights_path": str(outcome.weights_path),
        "onnx_path": str(outcome.onnx_path),
        "metrics_path": str(outcome.metrics_path),
        "overlay_path": str(outcome.overlay_path),
    }, error=None)
    return "succeeded"
