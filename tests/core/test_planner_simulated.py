"""Simulated results in the planner (core.planner.simulated, core.simulated) on PostgreSQL and SQLite: the candidate
and its search are marked, a simulated search ends without final trainings, and a real search never reuses a
simulated result (as a cached child, a predictor's point or a warm start)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Candidate, FinalModel, Run, Search
from core.predictor.training import scope_of, scope_searches, training_points
from core.results import EvaluationResult
from core.simulated import FINAL_SKIPPED, reusable_by
from server.store import Store
from tests.support.planning import drive, hashed_result, make_search


def simulated(session: Session, candidate_id: int) -> EvaluationResult:
    return hashed_result(session, candidate_id).model_copy(update={"simulated": True})


def searched(store: Store, search_id: int) -> tuple[Search, list[Run], list[Candidate], list[FinalModel]]:
    with store.session_factory() as s:
        runs = list(s.scalars(select(Run).where(Run.search_id == search_id)))
        finals = list(s.scalars(select(FinalModel).where(FinalModel.run_id.in_([r.id for r in runs]))))
        candidates = list(s.scalars(select(Candidate).where(Candidate.search_id == search_id)))
        return s.get_one(Search, search_id), runs, candidates, finals


def test_a_simulated_search_is_marked_and_every_run_succeeds_without_a_final(store: Store) -> None:
    search_id = make_search(store)
    assert drive(store.session_factory, search_id, simulated) == []
    search, runs, candidates, finals = searched(store, search_id)
    assert (search.status, search.simulated, search.status_reason) == ("succeeded", True, FINAL_SKIPPED)
    assert [r.status for r in runs] == ["succeeded", "succeeded"] and all(r.best_candidate_id for r in runs)
    assert finals == []
    trained = [c for c in candidates if c.status in ("succeeded", "cached")]
    assert trained and all(c.simulated for c in trained)
    assert not any(c.simulated for c in candidates if c.status == "rejected")


def test_a_real_search_is_not_marked_and_trains_its_finals(store: Store) -> None:
    search_id = make_search(store)
    drive(store.session_factory, search_id, hashed_result)
    search, runs, candidates, finals = searched(store, search_id)
    assert (search.status, search.simulated, search.status_reason) == ("succeeded", False, None)
    assert len(finals) == len(runs) == 2 and {f.status for f in finals} == {"succeeded"}
    assert not any(c.simulated for c in candidates)


def test_one_simulated_result_taints_a_search_of_real_ones(store: Store) -> None:
    first: list[int] = []

    def mixed(session: Session, candidate_id: int) -> EvaluationResult:
        first.append(candidate_id)
        return simulated(session, candidate_id) if len(first) == 1 else hashed_result(session, candidate_id)

    search_id = make_search(store)
    drive(store.session_factory, search_id, mixed)
    search, _, candidates, finals = searched(store, search_id)
    assert (search.status, search.simulated, search.status_reason) == ("succeeded", True, FINAL_SKIPPED)
    assert [c.id for c in candidates if c.simulated] == first[:1]
    assert finals == []


def test_a_real_search_reuses_no_simulated_result_and_a_simulated_one_does(store: Store) -> None:
    """Same team, dataset, recipe and seed: the same genomes, so the same dedup keys."""
    benchmark = make_search(store, seed=9)
    drive(store.session_factory, benchmark, simulated)
    with store.session_factory() as s:
        team_id = s.get_one(Search, benchmark).team_id
    real = make_search(store, seed=9)
    with store.session_factory() as s:  # the second search under the first one's team
        s.get_one(Search, real).team_id = team_id
        s.commit()
    drive(store.session_factory, real, hashed_result)
    _, _, candidates, finals = searched(store, real)
    assert not [c for c in candidates if c.status == "cached" or c.simulated]
    assert finals and {f.status for f in finals} == {"succeeded"}
    with store.session_factory() as s:
        ids = scope_searches(s, scope_of(s.get_one(Search, real)))
        assert set(ids) >= {benchmark, real}
        points = training_points(s, ids, reusable_by(s.get_one(Search, real)))
        real_rows = s.scalars(select(Candidate).where(Candidate.search_id == real, Candidate.status == "succeeded"))
        assert len(points) == len(list(real_rows))  # the benchmark's results are not a real search's points
    again = make_search(store, seed=9)
    with store.session_factory() as s:
        s.get_one(Search, again).team_id = team_id
        s.get_one(Search, again).simulated = True  # as it is once its first simulated result is recorded
        s.commit()
    drive(store.session_factory, again, simulated)
    _, _, candidates, _ = searched(store, again)
    assert any(c.status == "cached" for c in candidates)  # a simulated search reuses the results of its kind
    assert all(c.simulated for c in candidates if c.status in ("succeeded", "cached"))
