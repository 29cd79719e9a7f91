"""The RQ job functions of the training queue. Arguments are ids; everything else is read from SQL by the planner.

``train_candidate(candidate_id)`` and ``final_train(final_id)`` both run :func:`run_job`: the
shared claim → work → finish loop (:func:`core.job_runner.run_job`) with
:class:`TrainingWork`, which trains while a heartbeat thread keeps the row alive and watches
for a cancel; the planner moves the generation (or the run) on in the same transaction as the
outcome. The worker only decides *when*; every change of state is the planner's (through
:class:`core.orchestrator.Orchestrator`).
"""

from __future__ import annotations

import contextvars
import logging
import threading
from dataclasses import replace
from pathlib import Path
from types import TracebackType

from core import job_runner
from core.artifacts import ARTIFACT_FILES
from core.datasets.snapshot import check_snapshot
from core.jobs import EpochProgress, Job, JobKind, TrainingTask, cancelled_during
from core.orchestrator import Orchestrator
from core.results import EvaluationResult, Failure, FinalTrainingResult
from worker.context import WorkerContext, get_context
from worker.fetch import dataset_to_train
from worker.progress import TrainingCancelled

log = logging.getLogger(__name__)

# What a job function returns besides job_runner's NOT_CLAIMED, LOST and RECORDING_FAILED.
RECORDED_RESULT = "result recorded"
RECORDED_ERROR = "error recorded"
RECORDED_CANCEL = "stopped by the search's cancel"

Outcome = EvaluationResult | FinalTrainingResult | Failure


def train_candidate(candidate_id: int) -> str:
    """Train one child of a generation and record its result (or its error)."""
    return run_job(get_context(), Job(JobKind.TRAIN, candidate_id, _current_job_id()))


def final_train(final_id: int) -> str:
    """Final training of one of a run's architectures (threshold: its best A*): its test metrics and artifacts."""
    return run_job(get_context(), Job(JobKind.FINAL, final_id, _current_job_id()))


def run_job(ctx: WorkerContext, job: Job) -> str:
    """Claim ``job``'s row, train with ``ctx.trainer``, report the outcome once; a word on how it went."""
    return job_runner.run_job(TrainingWork(ctx), job, ctx.worker_name)


class TrainingWork:
    """One training job between claim and finish (:class:`core.job_runner.JobWork`): train under a heartbeat."""

    def __init__(self, ctx: WorkerContext) -> None:
        self.ctx = ctx
        self.cancelled = False
        """Whether the heartbeat saw the search cancelled while it trained."""

    def claim(self, job: Job, worker: str) -> TrainingTask | None:
        return self.ctx.orchestrator.claim(job, worker)

    def work(self, task: TrainingTask) -> Outcome:
        heartbeat = Heartbeat(self.ctx.orchestrator, task, self.ctx.settings.heartbeat_s)
        try:
            with heartbeat:
                return _train(self.ctx, task, heartbeat)
        except TrainingCancelled:
            if heartbeat.lost:
                raise job_runner.JobLost from None
            return Failure(cancelled_during(task.job.kind))
        finally:
            self.cancelled = heartbeat.cancelled

    def failed(self, task: TrainingTask, reason: str) -> Outcome:
        return Failure(reason)

    def finish(self, job: Job, outcome: Outcome) -> str:
        self.ctx.orchestrator.finish(job, outcome)
        if isinstance(outcome, Failure):
            return RECORDED_CANCEL if self.cancelled else RECORDED_ERROR
        return RECORDED_RESULT

    def fail(self, job: Job, reason: str) -> None:
        self.ctx.orchestrator.fail_job(job, reason)


def artifacts_dir(ctx: WorkerContext, task: TrainingTask) -> Path:
    """Where a final model is written: ``<data dir>/artifacts/search-<id>/run-<id>/final-<id>`` (a pareto run's
    several final trainings may run at once on one machine)."""
    return ctx.settings.artifacts_dir / f"search-{task.search_id}" / f"run-{task.run_id}" / f"final-{task.final_id}"


def _train(ctx: WorkerContext, task: TrainingTask, heartbeat: Heartbeat) -> EvaluationResult | FinalTrainingResult:
    # this machine's copy of the dataset, or the one fetched from the API (worker.fetch) when it lacks it
    task = replace(task, dataset=dataset_to_train(ctx.settings, task.dataset, task.dataset_snapshot))
    # refuse a copy that is not the dataset the search recorded (SnapshotMismatch: the job fails with it)
    check_snapshot(task.dataset, task.dataset_snapshot, ctx.settings.cache_dir)
    if task.job.kind is JobKind.TRAIN:
        return ctx.trainer.train_child(task, heartbeat.on_epoch, heartbeat.should_stop, heartbeat.should_prune)
    result = ctx.trainer.train_final(task, artifacts_dir(ctx, task), heartbeat.on_epoch, heartbeat.should_stop)
    kind, size = result.largest_artifact()
    if size > ctx.settings.max_artifact_bytes:
        raise ArtifactTooLarge(f"the final model's {ARTIFACT_FILES[kind].name} is {size} bytes, more than the "
                               f"{ctx.settings.max_artifact_bytes} the store keeps (AFFNAS_MAX_ARTIFACT_BYTES)")
    return result


class ArtifactTooLarge(ValueError):
    """A final model's file is larger than the store keeps: the final training fails with this reason."""


def _current_job_id() -> str:
    return job_runner.current_job_id("an RQ worker (`affnas worker`); call run_job() directly")


class Heartbeat:
    """While a job trains: refreshes its row's heartbeat every ``interval_s`` and records epoch progress.

    ``lost`` turns true when the row is no longer this job's (the reconciler re-queued it),
    ``cancelled`` when the search was cancelled; either way :meth:`should_stop` says so and
    training stops at its next epoch. Each epoch's beat carries the learning curve so far; when
    the planner answers that the child is pruned, :meth:`should_prune` gives the reason and
    training stops after that epoch with the result of the epochs it trained.
    """

    def __init__(self, orchestrator: Orchestrator, task: TrainingTask, interval_s: float) -> None:
        self.orchestrator = orchestrator
        self.task = task
        self.interval_s = interval_s
        self.lost = False
        self.cancelled = False
        self.prune_reason: str | None = None
        self._progress = EpochProgress(0, 0.0)
        self._stop = threading.Event()
        context = contextvars.copy_context()  # the thread's lines carry the job's ids too
        self._thread = threading.Thread(target=context.run, args=(self._run,), name="affnas-heartbeat",
                                        daemon=True)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self._stop.set()
        self._thread.join(timeout=self.interval_s * 2)

    def beat(self, progress: EpochProgress | None = None) -> None:
        """One heartbeat; a failed one (the database unreachable) is logged and left to the next."""
        try:
            liveness = self.orchestrator.beat(self.task, progress)
        except Exception:
            log.exception("heartbeat of %s failed", self.task.job.job_id)
            return
        self.lost = self.lost or not liveness.owned
        self.cancelled = liveness.cancelled
        if liveness.prune_reason is not None:  # only an epoch's beat answers it; the others' leave it be
            self.prune_reason = liveness.prune_reason

    def on_epoch(self, epoch: int, loss: float, val_accuracy: float | None = None) -> None:
        self._progress = self._progress.after(epoch, loss, val_accuracy)
        self.beat(self._progress)

    def should_stop(self) -> bool:
        return self.lost or self.cancelled

    def should_prune(self) -> str | None:
        return self.prune_reason

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            self.beat()  # a missed beat is the next one's to make; the reconciler tolerates several
