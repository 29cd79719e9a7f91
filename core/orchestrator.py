"""The orchestrator: runs :mod:`core.planner` transitions in transactions, then enqueues their jobs.

It is what the API calls (``start_search``, ``cancel_search``), what the worker's job
functions call (claim, heartbeat, finish) and what the reconciler calls (re-enqueue,
retry). Every method commits its transaction before touching Redis, so the queue never
holds work SQL does not know. If enqueueing fails after the commit, the rows stay
``queued`` with a job id Redis does not hold, and the reconciler enqueues them.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from typing import TypeVar

from redis.exceptions import RedisError
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.jobs import Job, Liveness, StaleJob, TrainingTask
from core.queueing import JobQueue
from core.results import FinalOutcome, TrainingOutcome
from core.settings import Settings

log = logging.getLogger(__name__)
T = TypeVar("T")


TRANSACTION_ATTEMPTS = 5
"""A transaction that lost a deadlock (PostgreSQL) or a lock wait (SQLite) is run again this often."""


def _retryable(exc: OperationalError) -> bool:
    code = getattr(exc.orig, "sqlstate", None)
    return code in ("40P01", "40001") or "database is locked" in str(exc.orig)


def in_transaction(session_factory: sessionmaker[Session], fn: Callable[[Session], T]) -> T:
    """Run ``fn`` in one transaction, again from the start if the database chose it as a deadlock victim."""
    for attempt in range(1, TRANSACTION_ATTEMPTS + 1):
        try:
            with session_factory.begin() as session:
                return fn(session)
        except OperationalError as exc:
            if attempt == TRANSACTION_ATTEMPTS or not _retryable(exc):
                raise
            log.info("transaction retried after %s (attempt %d)", exc.orig, attempt)
            time.sleep(0.05 * attempt)
    raise AssertionError("unreachable")


class Orchestrator:
    def __init__(self, session_factory: sessionmaker[Session], queue: JobQueue) -> None:
        self.session_factory = session_factory
        self.queue = queue

    def transact(self, fn: Callable[[Session], list[Job]]) -> list[Job]:
        """Run a planner transition in a transaction, then enqueue the jobs it returned."""
        jobs = in_transaction(self.session_factory, fn)
        self.enqueue(jobs)
        return jobs

    def enqueue(self, jobs: Iterable[Job]) -> None:
        """Push committed work to Redis; a failure is logged and left to the reconciler."""
        for job in jobs:
            try:
                self.queue.enqueue(job)
            except RedisError as exc:
                log.warning("could not enqueue %s (%s); the reconciler will retry", job.job_id, exc)

    # -- called by the API ---------------------------------------------------------------
    def start_search(self, search_id: int) -> None:
        """Spawn generation 1 of every run of a committed search and enqueue its children."""
        self.transact(lambda s: planner.start_search(s, search_id))

    def cancel_search(self, search_id: int) -> None:
        """Cancel the search: queued work is withdrawn, running children stop at their next epoch."""
        job_ids = in_transaction(self.session_factory, lambda s: planner.cancel_search(s, search_id))
        try:
            self.queue.withdraw(job_ids)
        except RedisError as exc:
            # The rows are already failed/cancelled: a job that still runs later claims nothing.
            log.warning("could not withdraw %d jobs of search %d (%s)", len(job_ids), search_id, exc)

    # -- called by workers ---------------------------------------------------------------
    def claim(self, job: Job, worker: str) -> TrainingTask | None:
        """queued → running for ``job``; what to train, or ``None`` when the row is not (or no longer) this job's."""
        return in_transaction(self.session_factory, lambda s: planner.claim(s, job, worker))

    def beat(self, task: TrainingTask, progress: tuple[int, float] | None = None) -> Liveness:
        """A training job's heartbeat (with its latest ``(epoch, loss)``); whether it should go on."""
        return in_transaction(self.session_factory, lambda s: planner.beat(s, task.job, task.search_id, progress))

    def finish(self, job: Job, outcome: TrainingOutcome | FinalOutcome) -> None:
        """Record how ``job`` ended and enqueue what comes next (the next generation, a final training)."""
        self.transact(lambda s: planner.finish(s, job, outcome))

    # -- called by the reconciler ----------------------------------------------------------
    def retry_stale(self, stale: StaleJob) -> None:
        """Re-queue a dead worker's job under a new job id, or record it failed once its attempts are used up."""
        self.transact(lambda s: planner.retry_stale(s, stale))


def build_orchestrator(settings: Settings) -> Orchestrator:
    """The orchestrator for the configured database and queue."""
    from core.db.session import session_factory_for

    return Orchestrator(session_factory_for(settings), JobQueue.from_settings(settings))

