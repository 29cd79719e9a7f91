"""The generation loop's transitions (core.planner) on PostgreSQL and SQLite.

These drive the planner directly, standing in for workers: claim a child, finish it
with a result or an error. The end-to-end tests (tests/e2e) run the same loop with
real worker processes.
"""

from __future__ import annotations

import threading

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.db.models import Candidate, FinalModel, Generation, Run, Search
from core.jobs import Job, JobKind
from core.orchestrator import in_transaction
from core.results import Failure
from search_space.cost import genome_cost
from search_space.space import SearchSpace, minimal_parent
from server.store import Store
from tests.support.planning import claim, make_search, run_child, run_final, stand_in_result


def slotted(session: Session, run_id: int, generation: int) -> list[Candidate]:
    return list(session.scalars(select(Candidate).where(
        Candidate.run_id == run_id, Candidate.generation == generation, Candidate.slot.is_not(None))
        .order_by(Candidate.slot)))


@pytest.fixture
def factory(store: Store) -> sessionmaker[Session]:
    return store.session_factory


def test_start_spawns_one_generation_per_run_and_is_idempotent(store: Store, factory: sessionmaker[Session]) -> None:
    sid = make_search(store)
    jobs = in_transaction(factory, lambda s: planner.start_search(s, sid))
    assert len(jobs) == 2 * 3 and {j.kind for j in jobs} == {JobKind.TRAIN}
    assert in_transaction(factory, lambda s: planner.start_search(s, sid)) == []
    with factory() as s:
        for run in s.scalars(select(Run).where(Run.search_id == sid)):
            children = slotted(s, run.id, 1)
            assert [c.slot for c in children] == [0, 1, 2]
            assert all(c.status == "queued" and c.flops <= run.flops_threshold for c in children)
            assert all(c.job_id == f"affnas-cand-{c.id}-a0" for c in children)
            assert len({c.hash for c in children}) == 3
        assert s.get_one(Search, sid).status == "queued"


def test_rejected_children_are_recorded_with_their_flops(store: Store, factory: sessionmaker[Session]) -> None:
    # The minimal parent has 191,552 flops. A threshold of 200,000 leaves room only for mutations
    # that shrink or keep its cost (a smaller kernel, the other activation): most others are rejected.
    parent_flops = genome_cost(minimal_parent(SearchSpace())).flops
    sid = make_search(store, flops_multipliers=[0.25], base_flops=800_000, children=2)
    in_transaction(factory, lambda s: planner.start_search(s, sid))
    with factory() as s:
        run = s.scalars(select(Run).where(Run.search_id == sid)).one()
        rejected = s.scalars(select(Candidate).where(Candidate.status == "rejected")).all()
        accepted = slotted(s, run.id, 1)
    assert run.flops_threshold == 200_000 > parent_flops
    assert len(accepted) == 2 and all(c.flops <= run.flops_threshold for c in accepted)
    assert rejected
    for c in rejected:
        assert c.slot is None and c.flops > run.flops_threshold and c.generation == 1
        assert c.rejection_reason == f"flops_over_threshold: {c.flops} > 200000 flops"


def test_a_threshold_no_child_fits_fails_the_run_and_keeps_what_it_rejected(
    store: Store, factory: sessionmaker[Session]
) -> None:
    sid = make_search(store, flops_multipliers=[0.25, 1.0], base_flops=400_000)  # 100,000 < the parent
    in_transaction(factory, lambda s: planner.start_search(s, sid))
    with factory() as s:
        small, large = s.scalars(select(Run).where(Run.search_id == sid).order_by(Run.multiplier)).all()
        assert small.status == "failed" and "children under 100000 flops" in (small.error or "")
        rejected = s.scalars(select(Candidate).where(Candidate.run_id == small.id)).all()
        assert rejected and {c.status for c in rejected} == {"rejected"}
        assert large.status == "queued" and len(slotted(s, large.id, 1)) == 3
        assert s.get_one(Search, sid).status == "queued"  # the other run goes on


def test_last_finisher_selects_the_lowest_penalty_and_spawns_the_next_generation(
    store: Store, factory: sessionmaker[Session]
) -> None:
    sid = make_search(store, flops_multipliers=[1.0])
    jobs = in_transaction(factory, lambda s: planner.start_search(s, sid))
    penalties = [0.5, 0.2, 0.7]
    assert run_child(factory, jobs[0], penalties[0]) == []
    assert run_child(factory, jobs[1], penalties[1]) == []
    next_jobs = run_child(factory, jobs[2], penalties[2])
    assert len(next_jobs) == 3
    with factory() as s:
        run = s.scalars(select(Run).where(Run.search_id == sid)).one()
        gen1 = s.scalars(select(Generation).where(Generation.run_id == run.id, Generation.index == 1)).one()
        best = s.get_one(Candidate, jobs[1].target_id)
        assert gen1.status == "closed" and gen1.selected_candidate_id == best.id
        assert run.parent_candidate_id == best.id == run.best_candidate_id and run.generation == 1
        gen2 = s.scalars(select(Generation).where(Generation.run_id == run.id, Generation.index == 2)).one()
        assert gen2.parent_candidate_id == best.id
        assert s.get_one(Search, sid).status == "running"
    final_jobs: list[Job] = []
    for job, p in zip(next_jobs, [0.3, 0.1, 0.4], strict=True):
        final_jobs += run_child(factory, job, p)
    assert [j.kind for j in final_jobs] == [JobKind.FINAL]
    with factory() as s:
        run = s.scalars(select(Run).where(Run.search_id == sid)).one()
        final = s.scalars(select(FinalModel).where(FinalModel.run_id == run.id)).one()
        assert run.generation == 2 and final.candidate_id == run.best_candidate_id
        assert s.get_one(Candidate, run.best_candidate_id).penalty == pytest.approx(0.1)
    assert final_jobs[0].target_id == final.id and final_jobs[0].job_id == f"affnas-final-{final.id}-a0"
    run_final(factory, final_jobs[0])
    with factory() as s:
        assert s.get_one(Search, sid).status == "succeeded"


def test_concurrent_finishers_advance_the_generation_exactly_once(
    store: Store, factory: sessionmaker[Session]
) -> None:
    sid = make_search(store, flops_multipliers=[1.0], children=6)
    jobs = in_transaction(factory, lambda s: planner.start_search(s, sid))
    for job in jobs:
        assert claim(factory, job)
    start = threading.Barrier(len(jobs))
    spawned: list[list[Job]] = []
    errors: list[BaseException] = []

    def finish(job: Job, penalty: float) -> None:
        try:
            start.wait()
            spawned.append(in_transaction(factory, lambda s: planner.finish(s, job, stand_in_result(penalty))))
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=finish, args=(job, 0.1 * (i + 1))) for i, job in enumerate(jobs)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert sorted(len(j) for j in spawned) == [0] * 5 + [6]
    with factory() as s:
        assert s.scalar(select(func.count()).select_from(Generation)) == 2
        assert s.scalar(select(func.count()).select_from(Candidate).where(Candidate.generation == 2)) == 6


def test_a_stale_or_repeated_job_writes_nothing(store: Store, factory: sessionmaker[Session]) -> None:
    sid = make_search(store, flops_multipliers=[1.0])
    job = in_transaction(factory, lambda s: planner.start_search(s, sid))[0]
    other = Job(JobKind.TRAIN, job.target_id, "some-other-job")
    with factory.begin() as s:
        assert planner.claim(s, other, "w") is None
        assert planner.claim(s, job, "w") is not None
    with factory.begin() as s:
        assert planner.claim(s, job, "w2") is None  # the job ran twice
        assert planner.finish(s, other, stand_in_result(0.1)) == []  # a stale job
    with factory() as s:
        row = s.get_one(Candidate, job.target_id)
        assert row.status == "running" and row.worker == "w" and row.penalty is None


def test_failed_children_do_not_stop_the_generation_but_all_failed_fails_the_run(
    store: Store, factory: sessionmaker[Session]
) -> None:
    sid = make_search(store, flops_multipliers=[0.5, 1.0])
    jobs = in_transaction(factory, lambda s: planner.start_search(s, sid))
    with factory() as s:
        run_of = {c.id: c.run_id for c in s.scalars(select(Candidate))}
    runs = sorted(set(run_of.values()))
    nxt: list[Job] = []
    for job in jobs:
        fails = run_of[job.target_id] == runs[0]  # every child of the first run fails
        nxt += run_child(factory, job, Failure("RuntimeError: injected") if fails else 0.3)
    with factory() as s:
        first, second = (s.get_one(Run, r) for r in runs)
        assert first.status == "failed" and "every child failed" in (first.error or "")
        assert second.status == "running" and second.generation == 1
        assert s.get_one(Search, sid).status == "running"
    for job in nxt:
        for final_job in run_child(factory, job, 0.2):
            run_final(factory, final_job)
    with factory() as s:
        search = s.get_one(Search, sid)
        assert search.status == "failed" and f"run {runs[0]}" in (search.status_reason or "")


def test_identical_children_reuse_a_finished_result(store: Store, factory: sessionmaker[Session]) -> None:
    first = make_search(store, flops_multipliers=[1.0], generations=1)
    for job in in_transaction(factory, lambda s: planner.start_search(s, first)):
        run_child(factory, job, 0.25)
    second = make_search(store, flops_multipliers=[1.0], generations=1)
    jobs = in_transaction(factory, lambda s: planner.start_search(s, second))
    assert [j.kind for j in jobs] == [JobKind.FINAL]  # every child cached: the run went straight to final training
    with factory() as s:
        cached = s.scalars(select(Candidate).where(Candidate.search_id == second)).all()
        assert {c.status for c in cached} == {"cached"}
        sources = {c.id: c for c in s.scalars(select(Candidate).where(Candidate.search_id == first))}
        for c in cached:
            assert c.cached_from_id in sources and sources[c.cached_from_id].hash == c.hash
            assert c.penalty == pytest.approx(0.25) and c.job_id is None
            assert c.history == sources[c.cached_from_id].history and len(c.history) == 1
    assert claim(factory, jobs[0])
    with factory() as s:  # a search of cached children starts running with its final training
        assert s.get_one(Search, second).status == "running"
    other_seed = make_search(store, flops_multipliers=[1.0], generations=1, seed=6)
    assert {j.kind for j in in_transaction(factory, lambda s: planner.start_search(s, other_seed))} == {JobKind.TRAIN}


def test_cancel_marks_queued_rows_and_returns_their_jobs(store: Store, factory: sessionmaker[Session]) -> None:
    sid = make_search(store)
    jobs = in_transaction(factory, lambda s: planner.start_search(s, sid))
    assert claim(factory, jobs[0])
    withdrawn = in_transaction(factory, lambda s: planner.cancel_search(s, sid))
    assert sorted(withdrawn) == sorted(j.job_id for j in jobs[1:])
    assert in_transaction(factory, lambda s: planner.cancel_search(s, sid)) == []
    with factory() as s:
        assert s.get_one(Search, sid).status == "cancelled"
        assert {r.status for r in s.scalars(select(Run).where(Run.search_id == sid))} == {"cancelled"}
        rows = {c.id: c for c in s.scalars(select(Candidate).where(Candidate.search_id == sid))}
        assert rows[jobs[0].target_id].status == "running"
        assert {rows[j.target_id].error for j in jobs[1:]} == {"cancelled before training"}
    # the running child reports back after the cancel: recorded, and nothing new is spawned
    assert in_transaction(factory, lambda s: planner.finish(s, jobs[0], Failure("cancelled during training"))) == []
