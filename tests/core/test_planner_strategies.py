"""Search strategies through the planner (core.planner.generations._propose), on PostgreSQL and SQLite.

The planner only records what a strategy proposes: the generation barrier, dedup and the
final training are the same for every strategy. Children here get stand-in results
(:func:`tests.support.planning.hashed_result`, a function of the genome), so a run's
course depends on the strategy alone.
"""

from __future__ import annotations

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Candidate, Generation, Run, Search
from core.results import EvaluationResult
from core.states import RANKED, CandidateStatus, SearchStatus
from search_space.genome import Genome
from search_space.space import SearchSpace, minimal_parent
from server.store import Store
from tests.support.planning import drive, hashed_result, make_search


def budget_result(session: Session, candidate_id: int) -> EvaluationResult:
    """:func:`hashed_result` trained on 10 crops for 2 epochs: 20 images × epochs, 1.25 s each."""
    return hashed_result(session, candidate_id).model_copy(update={"n_train": 10})


def _slotted(session: Session, search_id: int) -> list[Candidate]:
    return list(session.scalars(select(Candidate).where(Candidate.search_id == search_id,
                                                        Candidate.slot.is_not(None))
                                .order_by(Candidate.run_id, Candidate.generation, Candidate.slot)))


def test_random_proposes_samples_of_the_space_under_the_threshold(store: Store) -> None:
    sid = make_search(store, strategy="random", generations=3, children=3)
    drive(store.session_factory, sid, hashed_result)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        children = _slotted(s, sid)
        assert len(children) == 2 * 3 * 3
        assert all(c.mutation == "random sample" and c.parent_candidate_id is None for c in children)
        for run in s.scalars(select(Run).where(Run.search_id == sid)):
            mine = [c for c in children if c.run_id == run.id]
            assert all(c.flops <= run.flops_threshold for c in mine)
            assert len({c.canonical for c in mine}) == len(mine)  # never the same genome twice in a run
            assert run.best_candidate_id == min((c for c in mine if c.status in RANKED),
                                                key=lambda c: (c.penalty, c.id)).id
        generations = s.scalars(select(Generation).join(Run).where(Run.search_id == sid)).all()
        assert all(g.parent_candidate_id is None for g in generations)


def test_aging_samples_its_population_then_mutates_tournament_winners(store: Store) -> None:
    sid = make_search(store, strategy="aging", flops_multipliers=[1.0], generations=5, children=2, population=4,
                      sample_size=2)
    drive(store.session_factory, sid, hashed_result)
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        assert search.status == SearchStatus.SUCCEEDED and search.strategy_params == {"population": 4,
                                                                                       "sample_size": 2}
        children = _slotted(s, sid)
        by_id = {c.id: c for c in children}
        first_two = [c for c in children if c.generation <= 2]  # 4 trained children fill the population
        assert all(c.mutation == "random sample" and c.parent_candidate_id is None for c in first_two)
        for child in (c for c in children if c.generation > 2):
            parent = by_id[child.parent_candidate_id]
            # the parent is one of the 4 most recent trained children before this generation
            before = [c for c in children if c.generation < child.generation and c.status in RANKED]
            assert parent in before[-4:]
            assert child.canonical != parent.canonical and child.mutation != "random sample"


def test_the_default_strategy_records_each_childs_parent(store: Store) -> None:
    sid = make_search(store, flops_multipliers=[1.0], generations=3, children=2)
    drive(store.session_factory, sid, hashed_result)
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        assert (search.strategy, search.mutation_reach, search.fidelity, search.inherit) == (
            "evolution", "step", "full", False)
        for child in _slotted(s, sid):
            generation = s.get_one(Generation, child.generation_id)
            assert child.parent_candidate_id == generation.parent_candidate_id
            assert (child.parent_candidate_id is None) == (child.generation == 1)  # generation 1: the start genome


def test_resample_moves_further_than_a_step(store: Store) -> None:
    """From the minimal parent a step moves a value by its range's step; resample anywhere in the range."""
    space = SearchSpace()
    start = minimal_parent(space)
    moved: dict[str, list[float]] = {"step": [], "resample": []}  # each change, in steps of its range
    for reach in moved:
        sid = make_search(store, flops_multipliers=[6.0], generations=1, children=8, mutation=reach, seed=3)
        drive(store.session_factory, sid, hashed_result)
        with store.session_factory() as s:
            for child in _slotted(s, sid):
                genome = Genome.from_dict(child.genome)
                changes = [(genome.input_size - start.input_size, space.input_size.step),
                           (genome.head_filters - start.head_filters, space.head_filters.step)]
                for old, new in zip(start.blocks, genome.blocks, strict=False):
                    changes += [(new.filters - old.filters, space.filters.step),
                                (new.expand_filters - old.expand_filters, space.expand_filters.step),
                                (new.kernel_size - old.kernel_size, space.kernel_size.step)]
                moved[reach] += [abs(delta) / step for delta, step in changes if delta]
    assert moved["step"] and max(moved["step"]) <= 1
    assert max(moved["resample"]) > 1


def test_the_budget_counts_trained_children_only(store: Store, api_client, auth) -> None:
    response = api_client.post("/api/v1/searches", headers=auth, json={
        "dataset": "synthetic", "flops_multipliers": [1.0], "generations": 2, "children": 2, "epochs": 2,
        "strategy": "aging", "population": 2})
    assert response.status_code == 201, response.text
    created = response.json()
    assert (created["strategy"], created["population"], created["sample_size"]) == ("aging", 2, 2)
    assert created["budget"] == {"children_trained": 0, "images_trained": 0, "train_seconds": 0.0}
    drive(store.session_factory, created["id"], budget_result)
    with store.session_factory() as s:
        trained = [c for c in _slotted(s, created["id"]) if c.status == CandidateStatus.SUCCEEDED]
    search = api_client.get(f"/api/v1/searches/{created['id']}", headers=auth).json()
    assert search["budget"] == {"children_trained": len(trained), "images_trained": 20 * len(trained),
                                "train_seconds": pytest.approx(1.25 * len(trained))}


@pytest.mark.parametrize(("changes", "field", "message"), [
    ({"eta": 3}, None, "eta is a parameter of fidelity 'halving', not of 'full'"),
    ({"fidelity": "halving", "eta": 1}, "eta", "greater than or equal to 2"),
    ({"strategy": "random", "inherit": True}, None, "a random sample has no parent to inherit from"),
    ({"fidelity": "sometimes"}, "fidelity", "Input should be 'full' or 'halving'"),
    ({"inherit": "yes"}, "inherit", "Input should be a valid boolean"),
    ({"strategy": "annealing"}, "strategy", "Input should be 'evolution', 'random', 'aging' or 'nsga2'"),
    ({"mutation": "leap"}, "mutation", "Input should be 'step' or 'resample'"),
    ({"population": 8}, None, "population and sample_size are parameters of the aging strategy"),
    ({"strategy": "aging", "population": 4, "sample_size": 5}, None, "sample_size: at most population (4)"),
    ({"objective": "front"}, "objective", "Input should be 'threshold' or 'pareto'"),
    ({"final_front": 3}, "final_front", "final_front is a parameter of objective 'pareto', not of 'threshold'"),
    ({"objective": "pareto", "final_front": 21}, "final_front", "less than or equal to 20"),
    ({"objective": "pareto", "final_front": 0}, "final_front", "greater than or equal to 1"),
    ({"objective": "pareto", "strategy": "aging"}, "strategy",
     "objective pareto evolves its population by NSGA-II (strategy nsga2); got 'aging'"),
    ({"objective": "pareto", "strategy": "evolution"}, "strategy", "got 'evolution'"),
    ({"strategy": "nsga2"}, "strategy", "nsga2 is objective pareto's own strategy; under objective threshold choose"),
    ({"objective": "pareto", "sample_size": 2}, None, "are parameters of the aging strategy, not of 'nsga2'"),
])
def test_strategy_fields_are_checked(api_client, auth, store: Store, changes, field, message) -> None:
    body = {"dataset": "synthetic", "flops_multipliers": [1.0], "generations": 2, "children": 2, "epochs": 1,
            **changes}
    response = api_client.post("/api/v1/searches", headers=auth, json=body)
    assert response.status_code == 422, response.text
    errors = response.json()["detail"]
    assert any(message in e["msg"] and (field is None or e["loc"][-1] == field) for e in errors), errors
    with store.session_factory() as s:
        assert s.scalars(select(Search)).all() == []  # nothing half-written


def test_admission_follows_the_strategy(api_client, auth) -> None:
    """Evolution needs enough distinct mutations of the start genome (more with resample); random and aging need
    only some network of the space under each threshold."""
    tight = {"dataset": "synthetic", "flops_multipliers": [0.25], "base_flops": 800_000, "generations": 1,
             "epochs": 1}
    refused = api_client.post("/api/v1/searches", headers=auth, json={**tight, "children": 12})
    assert refused.status_code == 422 and "distinct mutations of the start genome" in refused.text
    assert api_client.post("/api/v1/searches", headers=auth,
                           json={**tight, "children": 12, "strategy": "random"}).status_code == 201
    too_small = api_client.post("/api/v1/searches", headers=auth, json={
        **tight, "base_flops": 100_000, "children": 2, "strategy": "random"})
    assert too_small.status_code == 422
    assert too_small.json()["detail"][0]["loc"] == ["body", "flops_multipliers", 0]
    assert "no network of this search space fits under its threshold of 25,000 flops" in too_small.text
    many = {"dataset": "synthetic", "flops_multipliers": [6.0], "generations": 1, "epochs": 1, "children": 40}
    assert api_client.post("/api/v1/searches", headers=auth, json=many).status_code == 422  # 14 step mutations
    assert api_client.post("/api/v1/searches", headers=auth, json={**many, "mutation": "resample"}).status_code == 201


def test_admission_of_a_pareto_search_judges_its_one_run(api_client, auth, settings) -> None:
    """Its one run is the largest multiplier's, named at that multiplier's place; its size is of one run."""
    body = {"dataset": "synthetic", "objective": "pareto", "flops_multipliers": [0.5, 1.0], "base_flops": 100_000,
            "generations": 1, "epochs": 1, "children": 2}
    refused = api_client.post("/api/v1/searches", headers=auth, json=body)
    assert refused.status_code == 422, refused.text
    [error] = refused.json()["detail"]
    assert error["loc"] == ["body", "flops_multipliers", 1]  # the run is under 1.0's threshold, 100,000 flops
    assert "multiplier 1.0: no network of this search space fits under its threshold of 100,000 flops" in error["msg"]
    children = 200  # a generation of the one run is within the cap, one of a run per multiplier is not
    assert 3 * children > settings.max_generation_children >= children
    wide = {**body, "flops_multipliers": [0.5, 1.0, 2.0], "children": children}
    del wide["base_flops"]
    assert api_client.post("/api/v1/searches", headers=auth, json={**wide, "objective": "threshold"}
                           ).status_code == 422
    accepted = api_client.post("/api/v1/searches", headers=auth, json=wide)
    assert accepted.status_code == 201, accepted.text
    assert [run["multiplier"] for run in accepted.json()["runs"]] == [2.0]
