"""The orchestrator: runs :mod:`core.planner` transitions in transactions, then enqueues their jobs.

It is the one door to the planner: what the API calls (``create_search``, ``start_search``,
``cancel_search``), what the worker's job
functions call (claim, heartbeat, finish) and what the reconciler calls (re-enqueue,
retry). Every method commits its transaction before touching Redis, so the queue never
holds work SQL does not know. If enqueueing fails after the commit, the rows stay
``queued`` with a job id Redis does not hold, and the reconciler enqueues them.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from datetime import datetime
from typing import TypeVar

from redis.exceptions import RedisError
from sqlalchemy.exc import DBAPIError, DisconnectionError, InterfaceError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.board import CommandOutcome
from core.jobs import EpochProgress, Job, Liveness, MeasureTask, StaleJob, TrainingTask
from core.queueing import JobQueue
from core.results import FinalOutcome, TrainingOutcome
from core.settings import Settings

log = logging.getLogger(__name__)
T = TypeVar("T")


TRANSACTION_ATTEMPTS = 5
"""A transaction that lost a deadlock (PostgreSQL) or a lock wait (SQLite) is run again this often."""
OUTAGE_BACKOFF_S = (0.25, 0.5, 1.0, 2.0, 4.0)
"""Waits between tries while the database is unreachable (the last one repeats)."""


def _lost_a_race(exc: BaseException) -> bool:
    """A deadlock victim or a serialisation failure (PostgreSQL), or a lock wait that timed out (SQLite)."""
    if not isinstance(exc, OperationalError):
        return False
    code = getattr(exc.orig, "sqlstate", None)
    return code in ("40P01", "40001") or "database is locked" in str(exc.orig)


def is_outage(exc: BaseException) -> bool:
    """Whether ``exc`` says a service is unreachable (not that the work itself is wrong).

    A lost connection or a refused one to the database, or any Redis connection error.
    Work that fails this way is tried again later; it does not count against its search.
    """
    if isinstance(exc, RedisError | ConnectionError | TimeoutError | DisconnectionError | InterfaceError):
        return True
    if isinstance(exc, DBAPIError) and exc.connection_invalidated:
        return True
    return isinstance(exc, OperationalError) and not _lost_a_race(exc)


def in_transaction(session_factory: sessionmaker[Session], fn: Callable[[Session], T], outage_s: float = 0.0) -> T:
    """Run ``fn`` in one transaction: again from the start if it lost a deadlock or a lock wait, and, for up
    to ``outage_s`` seconds, again while the database is unreachable."""
    deadline = time.monotonic() + outage_s
    attempt = outage = 0
    while True:
        try:
            with session_factory.begin() as session:
                return fn(session)
        except OperationalError as exc:
            attempt += 1
            if _lost_a_race(exc) and attempt < TRANSACTION_ATTEMPTS:
                log.info("transaction retried after %s (attempt %d)", exc.orig, attempt)
                time.sleep(0.05 * attempt)
                continue
            if not is_outage(exc) or time.monotonic() >= deadline:
                raise
            wait = OUTAGE_BACKOFF_S[min(outage, len(OUTAGE_BACKOFF_S) - 1)]
            outage += 1
            log.warning("database unreachable (%s); trying again in %.2f s", str(exc.orig).strip()[:200], wait)
            time.sleep(min(wait, max(0.0, deadline - time.monotonic())))


def create_search(session_factory: sessionmaker[Session], new: planner.NewSearch) -> int:
    """Record a validated search (``queued``) with one run per multiplier, in one transaction; its id.

    It does not wait out an outage: the API answers 503 and the client may submit again.
    """
    return in_transaction(session_factory, lambda s: planner.create_search(s, new))


class Orchestrator:
    """Transactions of the planner, then the queue.

    ``outage_s``: how long a transition waits out an unreachable database before it gives
    up (workers finishing a child should not throw its result away for a short outage).
    """

    def __init__(self, session_factory: sessionmaker[Session], queue: JobQueue, outage_s: float = 0.0) -> None:
        self.session_factory = session_factory
        self.queue = queue
        self.outage_s = outage_s

    def run(self, fn: Callable[[Session], T]) -> T:
        """``fn`` in one transaction (see :func:`in_transaction`)."""
        return in_transaction(self.session_factory, fn, self.outage_s)

    def transact(self, fn: Callable[[Session], list[Job]]) -> list[Job]:
        """Run a planner transition in a transaction, then enqueue the jobs it returned."""
        jobs = self.run(fn)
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
    def create_search(self, new: planner.NewSearch) -> int:
        """Record a validated search (``queued``); its id (see :func:`create_search`)."""
        return create_search(self.session_factory, new)

    def start_search(self, search_id: int) -> None:
        """Spawn generation 1 of every run of a committed search and enqueue its children."""
        self.transact(lambda s: planner.start_search(s, search_id))

    def cancel_search(self, search_id: int) -> None:
        """Cancel the search: queued work is withdrawn, running children stop at their next epoch."""
        self._withdraw(search_id, self.run(lambda s: planner.cancel_search(s, search_id)))

    def fail_search(self, search_id: int, reason: str) -> None:
        """End a search that cannot go on as ``failed`` with ``reason``; its queued work is withdrawn."""
        self._withdraw(search_id, self.run(lambda s: planner.fail_search(s, search_id, reason)))

    def _withdraw(self, search_id: int, job_ids: list[str]) -> None:
        try:
            self.queue.withdraw(job_ids)
        except RedisError as exc:
            # The rows are already failed/cancelled: a job that still runs later claims nothing.
            log.warning("could not withdraw %d jobs of search %d (%s)", len(job_ids), search_id, exc)

    # -- called by workers ---------------------------------------------------------------
    def claim(self, job: Job, worker: str) -> TrainingTask | None:
        """queued → running for ``job``; what to train, or ``None`` when the row is not (or no longer) this job's."""
        return self.run(lambda s: planner.claim(s, job, worker))

    def beat(self, task: TrainingTask, progress: EpochProgress | None = None) -> Liveness:
        """A training job's heartbeat (after an epoch: its epoch, loss and accuracy curve so far); whether it should
        go on, or stop after that epoch with its result so far (a pruned child).

        It does not wait out an outage: a missed heartbeat is simply the next one's to make.
        """
        return in_transaction(self.session_factory, lambda s: planner.beat(s, task.job, task.search_id, progress))

    def finish(self, job: Job, outcome: TrainingOutcome | FinalOutcome) -> None:
        """Record how ``job`` ended and enqueue what comes next (the next generation, a final training)."""
        self.transact(lambda s: planner.finish(s, job, outcome))

    def fail_job(self, job: Job, reason: str) -> None:
        """``job``'s outcome could not be recorded: the job and its run end ``failed`` with ``reason``."""
        self.run(lambda s: planner.fail_job(s, job, reason))

    # -- called by board agents ------------------------------------------------------------
    def claim_measurement(self, job: Job, agent: str) -> MeasureTask | None:
        """queued → running for a ``measure`` job; the file to measure, or ``None`` when the row is not this job's."""
        return self.run(lambda s: planner.claim_measurement(s, job, agent))

    def finish_measurement(self, job: Job, outcome: CommandOutcome) -> None:
        """Record what the board command gave for ``job`` (a reading, or why there is none)."""
        self.transact(lambda s: planner.finish_measurement(s, job, outcome))

    # -- called by the reconciler ----------------------------------------------------------
    def abandon_measurements(self, started_before: datetime) -> list[int]:
        """running → failed for measurements claimed before ``started_before`` and never finished; their ids."""
        return self.run(lambda s: planner.abandon_measurements(s, started_before=started_before))

    def retry_stale(self, stale: StaleJob) -> None:
        """Re-queue a dead worker's job under a new job id, or record it failed once its attempts are used up."""
        self.transact(lambda s: planner.retry_stale(s, stale))


def build_orchestrator(settings: Settings) -> Orchestrator:
    """The orchestrator for the configured database and queue."""
    from core.db.session import session_factory_for

    return Orchestrator(session_factory_for(settings), JobQueue.from_settings(settings), settings.db_outage_s)

