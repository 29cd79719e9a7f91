"""One claim → work → finish loop for every queue worker: `affnas worker` and `affnas board-agent`.

A job function hands :func:`run_job` the :class:`JobWork` of its kind (training a child or a
final model in :mod:`worker.tasks`, measuring a model on a board in :mod:`board_agent`). The
loop claims the job's row in SQL under the job's own id (``queued → running``), runs the work,
and records the outcome once: the work's own, or the failure its exception names. A job that
runs twice, or a stale job whose row was re-queued under a new job id, claims nothing and
writes nothing (:data:`NOT_CLAIMED`). Every line logged meanwhile carries the job's ids
(:func:`core.logs.log_context`). Torch-free.
"""

from __future__ import annotations

import logging
import os
import socket
import traceback
from typing import Protocol, TypeVar

from core.jobs import Job, JobKind
from core.logs import log_context
from core.orchestrator import is_outage

log = logging.getLogger(__name__)

# What a job function returns (RQ keeps it with the finished job for a while; SQL holds the outcome).
NOT_CLAIMED = "not claimed: another job owns this row, or it is finished"
LOST = "stopped: the row was re-queued under another job"
RECORDING_FAILED = "its outcome could not be recorded: the job is failed with the reason"


class Claimed(Protocol):
    """What a claim hands the work: a task of one search's run."""

    @property
    def search_id(self) -> int: ...

    @property
    def run_id(self) -> int: ...


TaskT = TypeVar("TaskT", bound=Claimed)
OutcomeT = TypeVar("OutcomeT")


class JobLost(Exception):
    """Raised by :meth:`JobWork.work` when the row stopped being this job's: nothing is recorded."""


class JobWork(Protocol[TaskT, OutcomeT]):
    """One kind of job between its claim and its finish."""

    def claim(self, job: Job, worker: str) -> TaskT | None:
        """``queued → running`` under ``job``'s id; what to work on, or ``None`` when the row is not this job's."""
        ...

    def work(self, task: TaskT) -> OutcomeT:
        """Do the work; raise :class:`JobLost` to stop without recording anything."""
        ...

    def failed(self, task: TaskT, reason: str) -> OutcomeT:
        """The outcome recorded when :meth:`work` raised (``reason``: the exception's text)."""
        ...

    def finish(self, job: Job, outcome: OutcomeT) -> str:
        """Record ``outcome`` for ``job``; a word on how it went."""
        ...

    def fail(self, job: Job, reason: str) -> None:
        """Recording the outcome failed (and not for an outage): end the job failed with ``reason``."""
        ...


def run_job(work: JobWork[TaskT, OutcomeT], job: Job, worker: str) -> str:
    """Claim ``job`` for ``worker``, run ``work`` on it, record the outcome once; a word on how it went."""
    candidate_id = job.target_id if job.kind is JobKind.TRAIN else None
    with log_context(job_id=job.job_id, candidate_id=candidate_id):
        task = work.claim(job, worker)
        if task is None:
            log.info("%s: not claimed (another worker has it, or it is no longer wanted)", job.job_id)
            return NOT_CLAIMED
        with log_context(search_id=task.search_id, run_id=task.run_id):
            log.info("%s: claimed by %s", job.job_id, worker)
            word = _work_and_finish(work, job, task)
            log.info("%s: %s", job.job_id, word)
            return word


def _work_and_finish(work: JobWork[TaskT, OutcomeT], job: Job, task: TaskT) -> str:
    try:
        outcome = work.work(task)
    except JobLost:
        return LOST
    except Exception as exc:
        log.exception("%s failed", job.job_id)
        outcome = work.failed(task, error_text(exc))
    try:
        return work.finish(job, outcome)
    except Exception as exc:
        if is_outage(exc):
            raise  # still unreachable after the orchestrator's wait: the reconciler takes the job up later
        log.exception("recording the outcome of %s failed", job.job_id)
        work.fail(job, f"recording its outcome failed: {error_text(exc)}")
        return RECORDING_FAILED


def error_text(exc: BaseException) -> str:
    """An exception as the one-line reason a failed job records (at most 2000 characters)."""
    lines = traceback.format_exception_only(type(exc), exc)
    return "".join(lines).strip()[:2000]


def worker_name(name: str | None = None) -> str:
    """The name a worker records with what it claims: ``name``, or ``<host>:<pid>``."""
    return name or f"{socket.gethostname()}:{os.getpid()}"


def current_job_id(where: str) -> str:
    """The id of the RQ job this process is running; ``RuntimeError`` saying ``where`` a job function runs."""
    from rq import get_current_job

    job = get_current_job()
    if job is None:
        raise RuntimeError(f"a job function runs inside {where}")
    return str(job.id)
