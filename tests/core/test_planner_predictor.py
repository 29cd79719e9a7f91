"""A predictor search through the planner (core.planner.predicted) on PostgreSQL and SQLite.

Children get :func:`tests.support.predicting.learnable_result` (a smooth function of the
genome), so a team's earlier searches teach the predictor something. Each search here is
driven to its end by :func:`tests.support.planning.drive`, as workers would.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from typing import Any

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Candidate, Generation, Run, Search
from core.planner.predicted import POOL_FACTOR, explored_count, picked
from core.predictor import (
    BY_ACCURACY,
    BY_FRONT,
    MIN_TRAINING_POINTS,
    MODEL,
    clear_cache,
    predictor_for,
    predictor_rank_correlation,
    scope_of,
    scope_searches,
)
from core.predictor.training import WHAT
from core.states import CandidateStatus, SearchStatus
from server.store import Store
from tests.support.planning import drive, stand_in_result
from tests.support.predicting import learnable_result, new_team, team_search

HISTORY: dict[str, Any] = {"strategy": "random", "flops_multipliers": [1.0, 2.0], "generations": 2, "children": 5}
"""A team's earlier search: 20 trained random samples (at least 8 distinct networks)."""
PREDICTED: dict[str, Any] = {"predictor": True, "flops_multipliers": [1.0], "generations": 2, "children": 4,
                             "seed": 9}


@pytest.fixture(autouse=True)
def fresh_fits() -> Iterator[None]:
    """Each test's databases are new: no fit of another test's is reused."""
    clear_cache()
    yield
    clear_cache()


def records(session: Session, search_id: int) -> list[dict[str, Any]]:
    """The search's generations' predictor records, by run then generation."""
    return [g.predictor for g in session.scalars(select(Generation).join(Run, Generation.run_id == Run.id)
                                                 .where(Run.search_id == search_id)
                                                 .order_by(Generation.run_id, Generation.index))]


def slotted(session: Session, search_id: int) -> list[Candidate]:
    return list(session.scalars(select(Candidate).where(Candidate.search_id == search_id, Candidate.slot.is_not(None))
                                .order_by(Candidate.run_id, Candidate.generation, Candidate.slot)))


def history(store: Store, team_id: int, **changes: Any) -> int:
    sid = team_search(store, team_id, **{**HISTORY, **changes})
    drive(store.session_factory, sid, learnable_result)
    return sid


# -- pure pieces ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("children", "explored"), [(1, 0), (2, 1), (3, 1), (4, 1), (5, 1), (6, 2), (8, 2), (10, 3)])
def test_a_quarter_of_the_trained_children_explore_rounded_half_up(children: int, explored: int) -> None:
    assert explored_count(children) == explored


def test_the_best_ranked_train_and_the_explored_are_drawn_reproducibly_from_the_rest() -> None:
    order = [7, 3, 9, 0, 1, 2, 4, 5, 6, 8, 10, 11]
    exploited, explored = picked(order, 4, random.Random("x"))
    assert exploited == [7, 3, 9] and len(explored) == 1 and explored[0] in order[3:]
    assert picked(order, 4, random.Random("x")) == (exploited, explored)
    assert {tuple(picked(order, 4, random.Random(i))[1]) for i in range(20)} != {tuple(explored)}  # it draws
    assert picked(order[:4], 4, random.Random("x")) == ([7, 3, 9, 0], [])  # a pool of λ: nothing to explore


# -- through the planner -------------------------------------------------------------------------------------------
def test_without_history_the_strategys_own_proposals_train_and_the_record_says_why(store: Store) -> None:
    alone = team_search(store, new_team(store), **PREDICTED)
    plain = team_search(store, new_team(store), **{**PREDICTED, "predictor": False})
    for sid in (alone, plain):
        drive(store.session_factory, sid, learnable_result)
    with store.session_factory() as s:
        assert s.get_one(Search, alone).status == SearchStatus.SUCCEEDED
        first, second = records(s, alone)
        assert records(s, plain) == [None, None]
        assert [c.canonical for c in slotted(s, alone)] == [c.canonical for c in slotted(s, plain)]  # exactly so
        assert all(c.predicted_accuracy is None for c in slotted(s, alone))
    assert first == {"model": None, "fitted_on": 0, "ranked_by": None, "proposed": 4, "trained": 4, "explored": 0,
                     "explored_slots": [], "seen_slots": [],
                     "fallback": f"0 {WHAT}, at least {MIN_TRAINING_POINTS} needed"}
    assert second["fallback"] == f"4 {WHAT}, at least {MIN_TRAINING_POINTS} needed"  # its own first generation


@pytest.mark.parametrize("strategy", ["evolution", "random", "aging"])
def test_a_fitted_predictor_trains_the_best_of_a_larger_pool(store: Store, strategy: str) -> None:
    team = new_team(store)
    history(store, team)
    sid = team_search(store, team, strategy=strategy, **PREDICTED)  # another seed: the same recipe still
    drive(store.session_factory, sid, learnable_result)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        generations = records(s, sid)
        children = slotted(s, sid)
        rejected = s.scalars(select(Candidate).where(Candidate.search_id == sid,
                                                     Candidate.status == CandidateStatus.REJECTED)).all()
    lam = PREDICTED["children"]
    assert len(generations) == 2 and len(children) == 2 * lam
    for index, record in enumerate(generations, start=1):
        assert record["model"] == MODEL and record["fallback"] is None and record["ranked_by"] == BY_ACCURACY
        assert lam < record["proposed"] <= POOL_FACTOR * lam and record["trained"] == lam
        assert record["explored"] == 1 and record["explored_slots"] == [lam - 1]
        mine = [c for c in children if c.generation == index]
        predicted = [c.predicted_accuracy for c in mine]
        assert all(p is not None for p in predicted)
        exploited = predicted[: lam - 1]
        assert exploited == sorted(exploited, reverse=True) and predicted[-1] <= min(exploited)
    assert generations[1]["fitted_on"] > generations[0]["fitted_on"] >= MIN_TRAINING_POINTS  # refitted
    assert all(r.generation in (1, 2) for r in rejected)  # what a constraint rejected is recorded as usual


def test_no_team_learns_from_another_teams_candidates(store: Store) -> None:
    rich, poor = new_team(store), new_team(store)
    history(store, rich)
    history(store, rich, seed=2)  # the rich team has many trained networks on the same dataset and recipe
    theirs = team_search(store, poor, **PREDICTED)
    mine = team_search(store, rich, **PREDICTED)
    for sid in (theirs, mine):
        drive(store.session_factory, sid, learnable_result)
    with store.session_factory() as s:
        first, second = records(s, theirs)
        own = len({c.canonical for c in slotted(s, theirs) if c.generation == 1})
        assert records(s, mine)[0]["fitted_on"] >= 2 * MIN_TRAINING_POINTS  # the rich team's own fits
        assert all(c.predicted_accuracy is None for c in slotted(s, theirs))
        search = s.get_one(Search, theirs)
        assert set(scope_searches(s, scope_of(search))) == {theirs}
    assert (first["fitted_on"], first["model"]) == (0, None)
    assert (second["fitted_on"], second["model"]) == (own, None)  # only its own first generation


def test_the_scope_is_the_dataset_recipe_and_inherit_not_the_seed_nor_the_penalty(store: Store) -> None:
    team = new_team(store)
    same = [team_search(store, team, **HISTORY), team_search(store, team, **{**HISTORY, "seed": 1}),
            team_search(store, team, **{**HISTORY, "penalty": "val_loss", "final_epochs": 3})]
    other = [team_search(store, team, **{**HISTORY, "epochs": 2}), team_search(store, team, **{**HISTORY, "lr": 0.01}),
             team_search(store, team, **{**HISTORY, "batch_size": 32}),
             team_search(store, team, **{**HISTORY, "strategy": "evolution", "inherit": True})]
    with store.session_factory() as s:
        assert scope_searches(s, scope_of(s.get_one(Search, same[0]))) == same
        for sid in other:
            assert scope_searches(s, scope_of(s.get_one(Search, sid))) == [sid]


def test_a_fit_is_reused_until_new_results_arrive(store: Store) -> None:
    team = new_team(store)
    sid = history(store, team)
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        fitted = predictor_for(s, search)
        assert predictor_for(s, search) is fitted
    drive(store.session_factory, team_search(store, team, **{**HISTORY, "seed": 3}), learnable_result)
    with store.session_factory() as s:
        refitted = predictor_for(s, s.get_one(Search, sid))
    assert refitted is not fitted and refitted.fitted_on > fitted.fitted_on


def test_constant_results_fall_back_with_their_reason(store: Store) -> None:
    team = new_team(store)
    constant = team_search(store, team, **HISTORY)
    drive(store.session_factory, constant, lambda s, cid: stand_in_result(0.5))
    sid = team_search(store, team, **{**PREDICTED, "generations": 1})
    drive(store.session_factory, sid, learnable_result)
    with store.session_factory() as s:
        [record] = records(s, sid)
    assert record["fallback"].endswith("all reached val_acc_mean 0.5: nothing to rank by") and record["model"] is None


@pytest.mark.parametrize("changes", [
    {"objective": "pareto", "population": 4, "constraints": ["latency"]},
    {"fidelity": "halving", "eta": 2, "epochs": 4, "inherit": True},
], ids=["pareto", "halving-inherit"])
def test_it_ranks_under_every_objective_and_fidelity(store: Store, changes: dict[str, Any]) -> None:
    team = new_team(store)
    scope = {k: v for k, v in changes.items() if k in ("epochs", "inherit")}
    history(store, team, **scope, **({"strategy": "evolution"} if scope.get("inherit") else {}))
    sid = team_search(store, team, **{**PREDICTED, **changes, "generations": 3})
    drive(store.session_factory, sid, learnable_result)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        generations = records(s, sid)
        children = slotted(s, sid)
    assert [r["model"] for r in generations] == [MODEL] * 3
    assert {r["ranked_by"] for r in generations} == {BY_FRONT if "objective" in changes else BY_ACCURACY}
    assert all(c.predicted_accuracy is not None for c in children)


def test_the_rank_correlation_is_read_from_the_store(store: Store) -> None:
    team = new_team(store)
    history(store, team)
    sid = team_search(store, team, **{**PREDICTED, "strategy": "random", "generations": 4, "children": 6})
    drive(store.session_factory, sid, learnable_result)
    with store.session_factory() as s:
        by_search = predictor_rank_correlation(s, search_id=sid)
        by_team = predictor_rank_correlation(s, team_id=team)
        everything = predictor_rank_correlation(s, search_id=sid, unseen=False)
        nothing = predictor_rank_correlation(s, team_id=new_team(store))
    assert by_search.n == by_team.n and 0 < by_search.n <= everything.n == 4 * 6
    assert by_search.tau is not None and by_search.tau > 0.3, by_search
    assert (nothing.tau, nothing.n) == (None, 0)
    with pytest.raises(ValueError, match="give exactly one"), store.session_factory() as s:
        predictor_rank_correlation(s)
