"""Where runs start (core.planner.starts) through start_search and advance, on PostgreSQL and SQLite: ``start:
sampled`` and ``warm_start`` for every strategy, ``started_from``, the run's constraints, and never another team's.

Children get stand-in results (:func:`tests.support.planning.hashed_result`, a function of the genome).
"""

from __future__ import annotations

import random
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.datasets.catalog import BUILTIN
from core.db.models import Candidate, DeviceProfileRow, Generation, Run, Search
from core.orchestrator import create_search
from core.planner.starts import warm_candidates
from core.states import RANKED, CandidateStatus, SearchStatus
from search_space.constraints import Limits
from search_space.devices import STM32F746G_DISCO
from search_space.genome import Genome
from search_space.mutation import mutation_children
from search_space.space import SearchSpace, in_search_space, minimal_parent
from search_space.starts import band_floor, sampled_parent
from search_space.strategies.starting import SAMPLED_START_ACTION, warm_action
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from tests.support.planning import SMALL_SEARCH, drive, hashed_result

AGING_SEARCH: dict[str, Any] = {"strategy": "aging", "population": 4, "sample_size": 2, "generations": 3,
                                "children": 2}
PARETO_SEARCH: dict[str, Any] = {"objective": "pareto", "population": 4, "generations": 3, "children": 2,
                                 "final_front": 2}


def new_team(store: Store) -> int:
    return store.create_team(f"starts-{random.randrange(1 << 30)}")[0].id


def team_search(store: Store, team_id: int, **changes: Any) -> int:
    """A search of :data:`SMALL_SEARCH` with ``changes`` for team ``team_id``, recorded (not started)."""
    request = SearchRequest(**{**SMALL_SEARCH, **changes})
    return create_search(store.session_factory, new_search(team_id, request, BUILTIN["synthetic"], STM32F746G_DISCO,
                                                           request.resolved_space()))


def searched(store: Store, team_id: int, **changes: Any) -> int:
    """A search of the team driven to its end (succeeded)."""
    sid = team_search(store, team_id, **changes)
    drive(store.session_factory, sid, hashed_result)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
    return sid


def runs_of(s: Session, sid: int) -> list[Run]:
    return list(s.scalars(select(Run).where(Run.search_id == sid).order_by(Run.id)))


def limits_of(s: Session, search: Search, run: Run) -> Limits:
    device = s.get_one(DeviceProfileRow, search.device_id).profile()
    return Limits.on(device, run.flops_threshold, search.precision, search.constraints)


def first_generation(s: Session, run: Run) -> list[Candidate]:
    return list(s.scalars(select(Candidate).where(Candidate.run_id == run.id, Candidate.generation == 1,
                                                  Candidate.slot.is_not(None)).order_by(Candidate.slot)))


def expected_warm(s: Session, team_id: int, sid: int, limits: Limits, count: int) -> list[int]:
    """The team's best trained, feasible, distinct candidates of earlier searches, worked out here independently."""
    search = s.get_one(Search, sid)
    rows = s.scalars(select(Candidate).join(Search, Search.id == Candidate.search_id).where(
        Search.team_id == team_id, Search.id < sid, Search.dataset_id == search.dataset_id)).all()
    best: dict[str, Candidate] = {}
    for c in rows:
        if c.status not in RANKED or not c.fully_trained or c.penalty is None:
            continue
        if limits.violation(Genome.from_dict(c.genome)) is None and (
                c.canonical not in best or (c.penalty, c.id) < (best[c.canonical].penalty, best[c.canonical].id)):
            best[c.canonical] = c
    return [c.id for c in sorted(best.values(), key=lambda c: (c.penalty, c.id))][:count]


# -- start: sampled ------------------------------------------------------------------------------------------
def test_a_sampled_evolution_run_grows_from_a_parent_near_its_threshold(store: Store) -> None:
    sid = searched(store, new_team(store), start="sampled", flops_multipliers=[0.5, 2.0])
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        for run in runs_of(s, sid):
            limits = limits_of(s, search, run)
            parent = sampled_parent(SearchSpace(), limits, search.seed, run.multiplier)
            assert parent is not None and parent != minimal_parent()
            children = first_generation(s, run)
            assert {Genome.from_dict(c.genome) for c in children} <= mutation_children(parent, SearchSpace())
            assert all(c.parent_candidate_id is None for c in children)  # the sampled parent is not a candidate
            assert run.started_from is None


def test_a_sampled_population_starts_near_its_threshold(store: Store) -> None:
    for changes in (AGING_SEARCH, PARETO_SEARCH):
        sid = searched(store, new_team(store), start="sampled", **changes)
        with store.session_factory() as s:
            search = s.get_one(Search, sid)
            for run in runs_of(s, sid):
                initial = [c for c in s.scalars(select(Candidate).where(Candidate.run_id == run.id,
                                                                        Candidate.generation <= 2))]
                assert len(initial) == 4  # the population of 4, two generations of 2
                floor = band_floor(run.flops_threshold)
                assert all(c.mutation == SAMPLED_START_ACTION and floor <= c.flops <= run.flops_threshold
                           and limits_of(s, search, run).violation(Genome.from_dict(c.genome)) is None
                           for c in initial)
                later = s.scalars(select(Candidate).where(Candidate.run_id == run.id, Candidate.generation == 3))
                assert all(c.parent_candidate_id is not None for c in later)  # then the strategy's own children


# -- warm_start ------------------------------------------------------------------------------------------------
def test_a_warm_evolution_run_grows_from_the_teams_best(store: Store) -> None:
    team = new_team(store)
    earlier = searched(store, team, flops_multipliers=[0.25, 1.0, 4.0])
    sid = searched(store, team, warm_start=True)
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        for run in runs_of(s, sid):
            limits = limits_of(s, search, run)
            [best] = expected_warm(s, team, sid, limits, 1)
            assert run.started_from == [best]
            warm = s.get_one(Candidate, best)
            assert warm.search_id == earlier and warm.flops <= run.flops_threshold
            generation = s.scalars(select(Generation).where(Generation.run_id == run.id, Generation.index == 1)).one()
            assert generation.parent_candidate_id == best
            children = first_generation(s, run)
            assert all(c.parent_candidate_id == best for c in children)
            assert {Genome.from_dict(c.genome) for c in children} <= mutation_children(
                Genome.from_dict(warm.genome), SearchSpace())


def test_a_warm_population_is_the_teams_best_cached_under_the_same_recipe(store: Store) -> None:
    for changes in (AGING_SEARCH, PARETO_SEARCH):
        team = new_team(store)
        searched(store, team, **changes)
        sid = searched(store, team, warm_start=True, **changes)
        with store.session_factory() as s:
            search = s.get_one(Search, sid)
            for run in runs_of(s, sid):
                expected = expected_warm(s, team, sid, limits_of(s, search, run), 4)
                assert run.started_from == expected and len(expected) == 4
                initial = list(s.scalars(select(Candidate).where(
                    Candidate.run_id == run.id, Candidate.generation <= 2, Candidate.slot.is_not(None))
                    .order_by(Candidate.generation, Candidate.slot)))
                assert [c.mutation for c in initial] == [warm_action(i) for i in expected]
                by_id = {i: s.get_one(Candidate, i) for i in expected}
                assert [c.canonical for c in initial] == [by_id[i].canonical for i in expected]
                # the same dataset and recipe: their results are the earlier ones, not trained again
                assert all(c.status == CandidateStatus.CACHED for c in initial)


def test_warm_candidates_meet_the_runs_constraints_and_space(store: Store) -> None:
    team = new_team(store)
    searched(store, team, flops_multipliers=[0.25, 4.0], start="sampled")  # many outside the run's limits or space
    searched(store, team, flops_multipliers=[0.25])  # small networks near the minimal genome: inside both
    narrow = {"input_size": {"low": 32, "high": 40}, "kernel_size": {"low": 2, "high": 9}}
    sid = searched(store, team, warm_start=True, flops_multipliers=[0.25], search_space=narrow, **AGING_SEARCH)
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        [run] = runs_of(s, sid)
        space = SearchSpace.from_overrides(narrow)
        limits = limits_of(s, search, run)
        assert run.started_from  # some qualified
        for candidate_id in run.started_from:
            genome = Genome.from_dict(s.get_one(Candidate, candidate_id).genome)
            assert limits.violation(genome) is None and in_search_space(genome, space)
        over = s.scalars(select(Candidate).join(Search).where(
            Search.team_id == team, Search.id < sid, Candidate.penalty.is_not(None),
            Candidate.flops > run.flops_threshold)).all()
        assert over and not {c.id for c in over} & set(run.started_from)  # larger networks were left out
        under = s.scalars(select(Candidate).join(Search).where(
            Search.team_id == team, Search.id < sid, Candidate.penalty.is_not(None),
            Candidate.flops <= run.flops_threshold)).all()
        outside = {c.id for c in under if not in_search_space(Genome.from_dict(c.genome), space)}
        assert outside and not outside & set(run.started_from)  # so were those outside the search's space
        assert run.started_from == [c.id for c in warm_candidates(s, search, space, limits, 4)]


def test_no_warm_candidate_records_an_empty_start_and_starts_as_start_says(store: Store) -> None:
    sid = searched(store, new_team(store), warm_start=True, start="sampled")
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        for run in runs_of(s, sid):
            assert run.started_from == []
            parent = sampled_parent(SearchSpace(), limits_of(s, search, run), search.seed, run.multiplier)
            assert parent is not None
            children = first_generation(s, run)
            assert {Genome.from_dict(c.genome) for c in children} <= mutation_children(parent, SearchSpace())


def test_a_warm_start_never_takes_another_teams_candidates(store: Store) -> None:
    team_a, team_b = new_team(store), new_team(store)
    a_search = searched(store, team_a, flops_multipliers=[0.25, 1.0], generations=3)
    b_alone = searched(store, team_b, warm_start=True, **AGING_SEARCH)
    with store.session_factory() as s:
        assert all(run.started_from == [] for run in runs_of(s, b_alone))  # A's search is on the same dataset
        assert s.get_one(Search, b_alone).dataset_id == s.get_one(Search, a_search).dataset_id
    b_earlier = searched(store, team_b, generations=1)
    b_warm = searched(store, team_b, warm_start=True, **AGING_SEARCH)
    b_evolution = searched(store, team_b, warm_start=True)
    with store.session_factory() as s:
        teams = {c.id: s.get_one(Search, c.search_id).team_id for c in s.scalars(select(Candidate))}
        for sid in (b_warm, b_evolution):
            started = [i for run in runs_of(s, sid) for i in (run.started_from or [])]
            assert started and {teams[i] for i in started} == {team_b}
            assert {s.get_one(Candidate, i).search_id for i in started} <= {b_alone, b_earlier, b_warm}


def test_warm_start_with_halving_and_inherit(store: Store) -> None:
    team = new_team(store)
    searched(store, team, flops_multipliers=[1.0], inherit=True, generations=2)
    for changes in ({"inherit": True}, {"fidelity": "halving", "children": 4}, {"fidelity": "halving", **AGING_SEARCH,
                                                                                  "children": 4}):
        sid = searched(store, team, flops_multipliers=[1.0], warm_start=True, start="sampled", **changes)
        with store.session_factory() as s:
            [run] = runs_of(s, sid)
            assert run.started_from and run.best_candidate_id is not None
            assert s.get_one(Candidate, run.best_candidate_id).search_id == sid  # its best is its own


def test_a_run_whose_sampled_start_finds_nothing_fails_with_the_reason(store: Store) -> None:
    """Admission refuses such a search; one recorded without it fails its run instead of starting elsewhere."""
    sid = team_search(store, new_team(store), start="sampled", flops_multipliers=[1.0], base_flops=1000)
    assert drive(store.session_factory, sid, hashed_result) == []
    with store.session_factory() as s:
        [run] = runs_of(s, sid)
        assert run.status == "failed" and s.get_one(Search, sid).status == SearchStatus.FAILED
        assert run.error == ("generation 1: sampled start: no network under 1000 flops that fit the device's "
                             "327,680 bytes of SRAM with an int8 arena and fit the device's 1,048,576 bytes of flash "
                             "as an int8 .tflite in 20,000 random draws of the space")
        assert s.scalars(select(Generation).where(Generation.run_id == run.id)).all() == []
