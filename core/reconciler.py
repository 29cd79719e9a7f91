"""The reconciler: finds work whose RQ job vanished and puts it back, or gives up.

SQL is the truth, Redis only carries work, so after any crash (a killed worker, a
flushed or restarted Redis, an API that died between commit and enqueue) the store
tells what should be happening. One pass:

1. searches still ``queued`` whose runs have no generation yet are started;
2. ``queued`` children and final trainings whose job Redis does not hold (and that are
   older than :data:`ENQUEUE_GRACE_S`) are enqueued again under the same job id;
3. ``running`` ones whose heartbeat is older than ``settings.stale_after_s`` (the worker died;
   workers beat every ``settings.heartbeat_s``)
   go back to ``queued`` under a new job id with ``attempts + 1``, or, after
   :data:`MAX_ATTEMPTS`, are recorded ``failed`` with the reason, and the generation goes on.

Every change is a conditional update, so reconcilers in several processes and
workers finishing at the same moment never double a candidate.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from datetime import timedelta
from functools import partial
from typing import Any

from redis.exceptions import RedisError
from sqlalchemy import exists, func, select, update
from sqlalchemy.orm import Session

from core import planner
from core.db.models import Candidate, FinalModel, Generation, Run, Search
from core.orchestrator import Orchestrator
from core.planner import Job, utcnow
from core.queueing import candidate_job_id, final_job_id
from core.settings import Settings

log = logging.getLogger(__name__)

ENQUEUE_GRACE_S = 5.0
"""A queued row younger than this may still be on its way to Redis."""
MAX_ATTEMPTS = 3
"""Runs of one child (or final training) before it is recorded failed."""


@dataclass
class PassReport:
    started: list[int] = field(default_factory=list)
    reenqueued: list[str] = field(default_factory=list)
    retried: list[str] = field(default_factory=list)
    gave_up: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.started or self.reenqueued or self.retried or self.gave_up)


class Reconciler:
    def __init__(self, orchestrator: Orchestrator, stale_after_s: float) -> None:
        self.orchestrator = orchestrator
        self.stale_after_s = stale_after_s

    def run_once(self) -> PassReport:
        report = PassReport()
        self._start_pending_searches(report)
        self._requeue_vanished(report)
        self._retry_stale(report)
        if report:
            log.info("reconciler: %s", report)
        return report

    # -- 1 ---------------------------------------------------------------------------------
    def _start_pending_searches(self, report: PassReport) -> None:
        with self.orchestrator.session_factory() as session:
            no_generation = ~exists().where(Generation.run_id == Run.id)
            ids = session.scalars(
                select(Search.id).join(Run, Run.search_id == Search.id)
                .where(Search.status == "queued", no_generation, Search.created_at < utcnow() - _grace())
                .distinct()
            ).all()
        for search_id in ids:
            self.orchestrator.start_search(search_id)
            report.started.append(search_id)

    # -- 2 ---------------------------------------------------------------------------------
    def _requeue_vanished(self, report: PassReport) -> None:
        cutoff = utcnow() - _grace()
        with self.orchestrator.session_factory() as session:
            children = session.execute(
                select(Candidate.id, Candidate.job_id).join(Search, Search.id == Candidate.search_id)
                .where(Candidate.status == "queued", _since(Candidate) < cutoff,
                       Search.status.in_(planner.SEARCH_ACTIVE))
            ).all()
            finals = session.execute(
                select(FinalModel.run_id, FinalModel.job_id)
                .where(FinalModel.status == "queued", _since(FinalModel) < cutoff)
            ).all()
        wanted = [j for _, j in children if j] + [j for _, j in finals if j]
        try:
            alive = self.orchestrator.queue.alive(wanted)
        except RedisError as exc:
            log.warning("reconciler: queue unreachable (%s)", exc)
            return
        jobs = [Job("train", cid, job_id) for cid, job_id in children if job_id and job_id not in alive]
        jobs += [Job("final", rid, job_id) for rid, job_id in finals if job_id and job_id not in alive]
        self.orchestrator.enqueue(jobs)
        report.reenqueued += [j.job_id for j in jobs]

    # -- 3 ---------------------------------------------------------------------------------
    def _retry_stale(self, report: PassReport) -> None:
        cutoff = utcnow() - timedelta(seconds=self.stale_after_s)
        with self.orchestrator.session_factory() as session:
            stale_children = session.execute(
                select(Candidate.id, Candidate.attempts, Candidate.job_id, Candidate.worker)
                .where(Candidate.status == "running", Candidate.heartbeat_at < cutoff)
            ).all()
            stale_finals = session.execute(
                select(FinalModel.run_id, FinalModel.attempts, FinalModel.job_id, FinalModel.worker)
                .where(FinalModel.status == "running", FinalModel.heartbeat_at < cutoff)
            ).all()
        for cid, attempts, job_id, worker in stale_children:
            self.orchestrator.transact(partial(self._retry_child, cid=cid, attempts=attempts, job_id=job_id,
                                               worker=worker, report=report))
        for rid, attempts, job_id, worker in stale_finals:
            self.orchestrator.transact(partial(self._retry_final, rid=rid, attempts=attempts, job_id=job_id,
                                               worker=worker, report=report))

    def _retry_child(
        self, session: Session, cid: int, attempts: int, job_id: str | None, worker: str | None, report: PassReport
    ) -> list[Job]:
        lost = f"worker {worker or '?'} stopped sending heartbeats (attempt {attempts + 1} of {MAX_ATTEMPTS})"
        if attempts + 1 >= MAX_ATTEMPTS:
            report.gave_up.append(job_id or str(cid))
            return planner.fail_waiting_candidate(session, cid, f"gave up: {lost}")
        new_job = candidate_job_id(cid, attempts + 1)
        won = planner.updated(
            session, update(Candidate)
            .where(Candidate.id == cid, Candidate.status == "running", Candidate.job_id == job_id)
            .values(status="queued", attempts=attempts + 1, job_id=new_job, worker=None,
                    started_at=None, progress_epoch=None, progress_loss=None, error=lost, heartbeat_at=utcnow())
        )
        if not won:
            return []
        report.retried.append(new_job)
        return [Job("train", cid, new_job)]

    def _retry_final(
        self, session: Session, rid: int, attempts: int, job_id: str | None, worker: str | None, report: PassReport
    ) -> list[Job]:
        lost = f"worker {worker or '?'} stopped sending heartbeats (attempt {attempts + 1} of {MAX_ATTEMPTS})"
        if attempts + 1 >= MAX_ATTEMPTS:
            report.gave_up.append(job_id or f"final-{rid}")
            planner.finish_final(session, rid, job_id, outcome=None, error=f"gave up: {lost}")
            return []
        new_job = final_job_id(rid, attempts + 1)
        won = planner.updated(
            session, update(FinalModel)
            .where(FinalModel.run_id == rid, FinalModel.status == "running", FinalModel.job_id == job_id)
            .values(status="queued", attempts=attempts + 1, job_id=new_job, worker=None,
                    error=lost, heartbeat_at=utcnow())
        )
        if not won:
            return []
        report.retried.append(new_job)
        return [Job("final", rid, new_job)]


def _since(model: type[Candidate] | type[FinalModel]) -> Any:
    """When a queued row last changed: ``heartbeat_at`` is set on re-queue, else its creation."""
    return func.coalesce(model.heartbeat_at, model.created_at)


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
