"""The orchestrator: runs :mod:`core.planner` transitions in transactions, then enqueues.

It is what the API calls (``start_search``, ``cancel_search``) and what the worker's
job functions call when a child or a final training ends. Every method commits its
transaction before touching Redis, so the queue never holds work SQL does not know.
If enqueueing fails after the commit, the rows stay ``queued`` with a job id Redis does
not hold, and the reconciler enqueues them.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from redis.exceptions import RedisError
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.planner import Job
from core.queueing import JobQueue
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
                if job.kind == "train":
                    self.queue.enqueue_candidate(job.target_id, job.job_id)
                else:
                    self.queue.enqueue_final(job.target_id, job.job_id)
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
    def candidate_succeeded(self, candidate_id: int, job_id: str | None, result: dict[str, Any]) -> None:
        self.transact(lambda s: planner.finish_candidate(s, candidate_id, job_id, result=result, error=None))

    def candidate_failed(self, candidate_id: int, job_id: str | None, error: str) -> None:
        self.transact(lambda s: planner.finish_candidate(s, candidate_id, job_id, result=None, error=error))

    def final_finished(
        self, run_id: int, job_id: str | None, *, outcome: dict[str, Any] | None, error: str | None
    ) -> None:
        in_transaction(
            self.session_factory, lambda s: planner.finish_final(s, run_id, job_id, outcome=outcome, error=error)
        )


def build_orchestrator(settings: Settings) -> Orchestrator:
    """The orchestrator for the configured database and queue."""
    from core.db.session import session_factory_for

    return Orchestrator(session_factory_for(settings), JobQueue.from_settings(settings))
