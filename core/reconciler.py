"""The reconciler: finds work whose RQ job vanished and puts it back, or gives up on it.

SQL is the truth, Redis only carries work, so after any crash (a killed worker, a
flushed or restarted Redis, an API that died between commit and enqueue) the store
tells what should be happening. The reconciler only decides *when*; the planner makes
every change. One pass:

1. searches still ``queued`` whose runs have no generation yet are started;
2. ``queued`` children and final trainings whose job Redis does not hold (and that have
   waited longer than :data:`ENQUEUE_GRACE_S`) are enqueued again under the same job id;
3. ``running`` ones whose heartbeat is older than ``settings.stale_after_s`` (the worker
   died; workers beat every ``settings.heartbeat_s``) are retried under a new job id, or,
   after :data:`core.jobs.MAX_ATTEMPTS`, recorded ``failed`` with the reason, and the
   generation goes on;
4. board measurements (``affnas board-agent``) queued whose job was lost are enqueued again
   (with step 2), and ones claimed longer ago than their job's timeout with no result are
   recorded ``failed`` (not retried: the board may be in any state).

Every change is a conditional update, so reconcilers in several processes and workers
finishing at the same moment never double a candidate.

No single search can stop the loop: each search's step runs in its own transaction and
its failure is caught. A search whose step fails on :data:`STRIKES` passes in a row (for
a reason other than an outage of the database or Redis) is ended ``failed`` with that
reason, and every other search goes on.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import timedelta
from functools import partial

from redis.exceptions import RedisError

from core import planner
from core.db.types import utcnow
from core.jobs import JobKind
from core.logs import log_context
from core.orchestrator import Orchestrator, is_outage
from core.queueing import JOB_FUNCTIONS
from core.settings import Settings

log = logging.getLogger(__name__)

ENQUEUE_GRACE_S = 5.0
"""A queued row younger than this may still be on its way to Redis."""
STRIKES = 2
"""Passes in a row in which a search's step fails before the search is ended ``failed``."""


@dataclass
class PassReport:
    started: list[int] = field(default_factory=list)
    reenqueued: list[str] = field(default_factory=list)
    retried: list[str] = field(default_factory=list)
    gave_up: list[str] = field(default_factory=list)
    abandoned: list[int] = field(default_factory=list)
    """Board measurements failed this pass: claimed, and no result past their job's timeout."""
    step_failed: list[int] = field(default_factory=list)
    """Searches whose step failed this pass."""
    ended: list[int] = field(default_factory=list)
    """Searches ended ``failed`` this pass, their step having failed :data:`STRIKES` passes in a row."""

    def __bool__(self) -> bool:
        return bool(self.started or self.reenqueued or self.retried or self.gave_up or self.abandoned
                    or self.step_failed)


class Reconciler:
    def __init__(self, orchestrator: Orchestrator, stale_after_s: float) -> None:
        self.orchestrator = orchestrator
        self.stale_after_s = stale_after_s
        self._strikes: dict[int, int] = {}

    def run_once(self) -> PassReport:
        report = PassReport()
        self._start_pending_searches(report)
        self._requeue_vanished(report)
        self._retry_stale(report)
        self._abandon_measurements(report)
        for search_id in set(self._strikes) - set(report.step_failed):
            del self._strikes[search_id]  # a strike counts only in consecutive passes
        if report:
            log.info("reconciler: %s", report)
        return report

    def _step(self, search_id: int, what: str, step: Callable[[], None], report: PassReport) -> bool:
        """Run one search's step on its own; a failure is caught, and the search ended after :data:`STRIKES`."""
        with log_context(search_id=search_id):
            return self._step_of_search(search_id, what, step, report)

    def _step_of_search(self, search_id: int, what: str, step: Callable[[], None], report: PassReport) -> bool:
        try:
            step()
            return True
        except Exception as exc:
            if is_outage(exc):
                log.warning("reconciler: %s of search %d waits for an outage to end (%s)", what, search_id, exc)
                return False
            log.exception("reconciler: %s of search %d failed", what, search_id)
            if search_id not in report.step_failed:
                report.step_failed.append(search_id)
                self._strikes[search_id] = self._strikes.get(search_id, 0) + 1
            if self._strikes[search_id] >= STRIKES:
                reason = f"{what} failed {STRIKES} times in a row: {type(exc).__name__}: {exc}"[:2000]
                try:
                    self.orchestrator.fail_search(search_id, reason)
                    report.ended.append(search_id)
                    del self._strikes[search_id]
                except Exception:
                    log.exception("reconciler: could not end search %d", search_id)
            return False

    def _start_pending_searches(self, report: PassReport) -> None:
        with self.orchestrator.session_factory() as session:
            ids = planner.unstarted_searches(session, created_before=utcnow() - _grace())
        for search_id in ids:
            if self._step(search_id, "starting it", partial(self.orchestrator.start_search, search_id), report):
                report.started.append(search_id)

    def _requeue_vanished(self, report: PassReport) -> None:
        with self.orchestrator.session_factory() as session:
            waiting = planner.waiting_jobs(session, queued_before=utcnow() - _grace())
        try:
            alive = self.orchestrator.queue.alive([job.job_id for job in waiting])
        except RedisError as exc:
            log.warning("reconciler: queue unreachable (%s)", exc)
            return
        lost = [job for job in waiting if job.job_id not in alive]
        self.orchestrator.enqueue(lost)
        report.reenqueued += [job.job_id for job in lost]

    def _retry_stale(self, report: PassReport) -> None:
        with self.orchestrator.session_factory() as session:
            stale = planner.stale_jobs(session, heartbeat_before=utcnow() - timedelta(seconds=self.stale_after_s))
        for job in stale:
            if self._step(job.search_id, f"retrying {job.job.job_id}", partial(self.orchestrator.retry_stale, job),
                          report):
                (report.gave_up if planner.gives_up(job) else report.retried).append(job.job.job_id)


    def _abandon_measurements(self, report: PassReport) -> None:
        timeout = timedelta(seconds=JOB_FUNCTIONS[JobKind.MEASURE].timeout_s)
        report.abandoned += self.orchestrator.abandon_measurements(started_before=utcnow() - timeout)


def _grace() -> timedelta:
    return timedelta(seconds=ENQUEUE_GRACE_S)


def reconciler_for(settings: Settings, orchestrator: Orchestrator) -> ReconcilerThread:
    """The background reconciler of an API process, configured from ``settings``."""
    return ReconcilerThread(Reconciler(orchestrator, settings.stale_after_s), settings.reconcile_interval_s)


class ReconcilerThread(threading.Thread):
    """Runs :meth:`Reconciler.run_once` every ``interval_s`` until :meth:`stop`."""

    def __init__(self, reconciler: Reconciler, interval_s: float) -> None:
        super().__init__(name="affnas-reconciler", daemon=True)
        self.reconciler = reconciler
        self.interval_s = interval_s
        self._stop_event = threading.Event()

    def run(self) -> None:
        while not self._stop_event.wait(self.interval_s):
            try:
                self.reconciler.run_once()
            except Exception:  # a pass that fails is retried next interval; never kill the thread
                log.exception("reconciler pass failed")

    def stop(self) -> None:
        self._stop_event.set()
