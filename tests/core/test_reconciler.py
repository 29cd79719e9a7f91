"""The reconciler against a real Redis and both databases: vanished jobs come back, dead workers' work is retried."""

from __future__ import annotations

from datetime import timedelta

import pytest
from redis import Redis
from sqlalchemy import select

from core import planner
from core.db.models import Candidate, FinalModel, Run, Search
from core.jobs import MAX_ATTEMPTS, Job, JobKind
from core.orchestrator import Orchestrator, in_transaction
from core.queueing import JobQueue, get_queue
from core.reconciler import Reconciler
from core.settings import Settings
from server.store import Store
from tests.support.planning import claim, make_search, run_child, stand_in_result

STALE_S = 30.0


@pytest.fixture
def orchestrator_real(store: Store, settings: Settings) -> Orchestrator:
    return Orchestrator(store.session_factory, JobQueue(get_queue(settings)))


def age(store: Store, seconds: float, **where: object) -> None:
    """Move rows' clocks back, as if ``seconds`` had passed."""
    with store.session_factory.begin() as s:
        for c in s.scalars(select(Candidate).filter_by(**where)):
            c.created_at -= timedelta(seconds=seconds)
            if c.heartbeat_at is not None:
                c.heartbeat_at -= timedelta(seconds=seconds)
        for search in s.scalars(select(Search)):
            search.created_at -= timedelta(seconds=seconds)


def queued_ids(orchestrator: Orchestrator) -> set[str]:
    return set(orchestrator.queue.queue.get_job_ids())


def test_jobs_lost_with_redis_are_enqueued_again(store: Store, orchestrator_real: Orchestrator,
                                                 settings: Settings) -> None:
    sid = make_search(store)
    orchestrator_real.start_search(sid)
    with store.session_factory() as s:
        job_ids = {c.job_id for c in s.scalars(select(Candidate).where(Candidate.status == "queued"))}
    assert queued_ids(orchestrator_real) == job_ids
    Redis.from_url(str(settings.redis_url)).flushdb()
    reconciler = Reconciler(orchestrator_real, STALE_S)
    assert reconciler.run_once().reenqueued == []  # too young: may still be on its way to Redis
    age(store, 60)
    report = reconciler.run_once()
    assert set(report.reenqueued) == job_ids
    assert queued_ids(orchestrator_real) == job_ids
    assert not reconciler.run_once()  # nothing more to do


def test_a_search_committed_but_never_started_is_started(store: Store, orchestrator_real: Orchestrator) -> None:
    sid = make_search(store)  # the API died between its commit and start_search
    age(store, 60)
    report = Reconciler(orchestrator_real, STALE_S).run_once()
    assert report.started == [sid]
    assert len(queued_ids(orchestrator_real)) == 6


def test_a_dead_workers_child_is_retried_under_a_new_job_then_given_up(
    store: Store, orchestrator_real: Orchestrator
) -> None:
    sid = make_search(store, flops_multipliers=[1.0])
    orchestrator_real.start_search(sid)
    factory = store.session_factory
    with factory() as s:
        victim = s.scalars(select(Candidate).where(Candidate.slot == 0)).one()
    reconciler = Reconciler(orchestrator_real, STALE_S)
    job_id = victim.job_id
    for attempt in range(1, MAX_ATTEMPTS):
        job = Job(JobKind.TRAIN, victim.id, job_id)
        assert claim(factory, job, f"dead-{attempt}")
        assert not reconciler.run_once().retried  # heartbeat fresh: the worker is alive
        age(store, STALE_S + 5, id=victim.id)
        report = reconciler.run_once()
        assert report.retried == [job_id]
        with factory() as s:
            row = s.get_one(Candidate, victim.id)
            assert (row.status, row.attempts, row.worker) == ("queued", attempt, None)
            assert "stopped sending heartbeats" in (row.error or "")
        assert row.job_id == f"affnas-cand-{victim.id}-a{attempt}"
        assert row.job_id in queued_ids(orchestrator_real)
        # the dead worker's job, should it ever come back, can neither claim nor finish the row
        with factory.begin() as s:
            assert planner.claim(s, job, "zombie") is None
            assert planner.finish(s, job, stand_in_result(0.0)) == []
        job_id = row.job_id
    assert claim(factory, Job(JobKind.TRAIN, victim.id, job_id), "dead-last")
    age(store, STALE_S + 5, id=victim.id)
    assert reconciler.run_once().gave_up == [job_id]
    with factory() as s:
        row = s.get_one(Candidate, victim.id)
        assert row.status == "failed" and (row.error or "").startswith("gave up:")
    # the other children finish; the generation closes without the given-up child
    with factory() as s:
        others = s.scalars(select(Candidate).where(Candidate.search_id == sid, Candidate.slot > 0)).all()
    nxt: list[Job] = []
    for c in others:
        nxt += run_child(factory, Job(JobKind.TRAIN, c.id, c.job_id), 0.4)
    assert len(nxt) == 3


def test_cancelled_search_work_is_not_resurrected(store: Store, orchestrator_real: Orchestrator,
                                                  settings: Settings) -> None:
    sid = make_search(store)
    orchestrator_real.start_search(sid)
    orchestrator_real.cancel_search(sid)
    assert queued_ids(orchestrator_real) == set()
    age(store, 60)
    assert not Reconciler(orchestrator_real, STALE_S).run_once()
    assert queued_ids(orchestrator_real) == set()


def test_a_dead_workers_final_training_is_retried_then_the_run_fails(store: Store, orchestrator_real: Orchestrator):
    sid = make_search(store, flops_multipliers=[1.0], generations=1)
    factory = store.session_factory
    final_jobs: list[Job] = []
    for job in in_transaction(factory, lambda s: planner.start_search(s, sid)):
        final_jobs += run_child(factory, job, 0.3)
    [job] = final_jobs
    reconciler = Reconciler(orchestrator_real, STALE_S)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        assert claim(factory, job, f"dead-{attempt}")
        age_final(store, STALE_S + 5)
        report = reconciler.run_once()
        with factory() as s:
            final = s.get_one(FinalModel, job.target_id)
        if attempt < MAX_ATTEMPTS:
            assert report.retried == [job.job_id]
            assert (final.status, final.attempts, final.job_id) == ("queued", attempt,
                                                                    f"affnas-final-{job.target_id}-a{attempt}")
            assert final.job_id in queued_ids(orchestrator_real)
            job = Job(JobKind.FINAL, job.target_id, final.job_id)
        else:
            assert report.gave_up == [job.job_id]
            assert final.status == "failed" and (final.error or "").startswith("gave up:")
    with factory() as s:
        run = s.get_one(Run, s.get_one(FinalModel, job.target_id).run_id)
        search = s.get_one(Search, sid)
    assert run.status == "failed" and (run.error or "").startswith("final training: gave up:")
    assert search.status == "failed"


def age_final(store: Store, seconds: float) -> None:
    with store.session_factory.begin() as s:
        for final in s.scalars(select(FinalModel)):
            if final.heartbeat_at is not None:
                final.heartbeat_at -= timedelta(seconds=seconds)


def poison(store: Store, search_id: int) -> None:
    """Store a search space no version of the API would accept, as a bug or an old release might have."""
    with store.session_factory.begin() as s:
        s.get_one(Search, search_id).search_space = {"strides": [1, 3]}


def test_a_poisoned_search_is_failed_in_two_passes_and_the_others_go_on(
    store: Store, orchestrator_real: Orchestrator, settings: Settings
) -> None:
    healthy = make_search(store, flops_multipliers=[1.0])
    orchestrator_real.start_search(healthy)
    poisoned = make_search(store, flops_multipliers=[1.0])
    poison(store, poisoned)
    age(store, 60)
    with store.session_factory() as s:
        lost = s.scalars(select(Candidate.job_id).where(Candidate.search_id == healthy)).first()
    orchestrator_real.queue.withdraw([lost])  # a job removed from Redis meanwhile
    reconciler = Reconciler(orchestrator_real, STALE_S)
    first = reconciler.run_once()
    assert first.step_failed == [poisoned] and first.ended == [] and first.started == []
    assert first.reenqueued == [lost]
    with store.session_factory() as s:
        assert s.get_one(Search, poisoned).status == "queued"
    second = reconciler.run_once()
    assert second.ended == [poisoned]
    with store.session_factory() as s:
        search = s.get_one(Search, poisoned)
        runs = s.scalars(select(Run).where(Run.search_id == poisoned)).all()
        assert s.get_one(Search, healthy).status == "queued"
    assert search.status == "failed" and "starting it failed 2 times in a row" in (search.status_reason or "")
    assert "strides" in (search.status_reason or "")
    assert {r.status for r in runs} == {"failed"}
    assert not reconciler.run_once()  # nothing left to do, for either search
    assert lost in queued_ids(orchestrator_real)


def test_an_outage_does_not_count_against_a_search(store: Store, orchestrator_real: Orchestrator) -> None:
    from sqlalchemy.exc import OperationalError

    from core.reconciler import PassReport

    reconciler = Reconciler(orchestrator_real, STALE_S)

    def unreachable() -> None:
        raise OperationalError("SELECT 1", {}, ConnectionRefusedError("connection refused"))

    for _ in range(3):
        report = PassReport()
        assert reconciler._step(7, "starting it", unreachable, report) is False
        assert report.step_failed == [] and report.ended == []
