"""The objectives of a search (search_space.objectives): how runs are laid out, ranked, promoted and finally trained."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space import concepts
from search_space.devices import BASE_FLOPS, flops_threshold
from search_space.fidelity import RungResult, promoted
from search_space.mutation import Offspring
from search_space.objectives import (
    DEFAULT_FINAL_FRONT,
    FINAL_FRONT,
    OBJECTIVES,
    PARETO,
    THRESHOLD,
    Contender,
    RunPlan,
)
from search_space.pareto import Objectives, non_dominated, pareto_ranks
from search_space.registry import Problem, resolve_parameters
from search_space.strategies import AGING, EVOLUTION, NSGA2, STRATEGIES, Admitting, Proposing, Strategy

threshold, pareto = OBJECTIVES.get(THRESHOLD), OBJECTIVES.get(PARETO)

# A rung by hand: c1, c2, c3 are the front (c2 the most crowded of it), c4 is dominated by c1 and c5 by c3.
RUNG = [
    Contender(11, Objectives(0.30, 2.0, 200_000), slot=0),
    Contender(12, Objectives(0.32, 1.9, 190_000), slot=1),
    Contender(13, Objectives(0.60, 0.4, 40_000), slot=2),
    Contender(14, Objectives(0.35, 2.5, 250_000), slot=3),
    Contender(15, Objectives(0.70, 0.5, 50_000), slot=4),
]


def test_the_objectives_in_order_the_first_the_default() -> None:
    assert (OBJECTIVES.names(), OBJECTIVES.default) == (("threshold", "pareto"), "threshold") == ((THRESHOLD, PARETO),
                                                                                                  THRESHOLD)
    assert concepts.OBJECTIVES is OBJECTIVES
    assert (threshold.multi_objective, pareto.multi_objective) == (False, True)
    assert (threshold.parameters, pareto.parameters) == ((), (FINAL_FRONT,))
    assert resolve_parameters(pareto.parameters, {}, 4) == {"final_front": DEFAULT_FINAL_FRONT} == {"final_front": 5}
    assert resolve_parameters(pareto.parameters, {"final_front": 2}, 4) == {"final_front": 2}
    assert all(o.description and o.title for o in OBJECTIVES)


# -- runs -------------------------------------------------------------------------------------------------------


def test_threshold_lays_out_one_run_per_multiplier_in_the_requests_order() -> None:
    assert threshold.runs((2.0, 0.5, 1.0), BASE_FLOPS) == (
        RunPlan(2.0, flops_threshold(2.0), 0), RunPlan(0.5, flops_threshold(0.5), 1), RunPlan(1.0, BASE_FLOPS, 2))


def test_pareto_lays_out_one_run_under_the_largest_multiplier() -> None:
    assert pareto.runs((1.0, 4.0, 0.5, 4.0), BASE_FLOPS) == (RunPlan(4.0, flops_threshold(4.0), 1),)
    assert pareto.runs((0.25,), 1000) == (RunPlan(0.25, 250, 0),)
    with pytest.raises(ValueError, match="flops_multipliers: at least one"):
        pareto.runs((), BASE_FLOPS)
    with pytest.raises(ValueError, match="multiplier: must be between"):
        pareto.runs((1.0, 7.0), BASE_FLOPS)


# -- strategies -------------------------------------------------------------------------------------------------


class _FrontSampler(Strategy):
    """A throwaway multi-objective strategy, registered for one test."""

    name = "front_sampler"
    title = description = "a test's"
    multi_objective = True

    def admission(self, admitting: Admitting) -> list[Problem]:
        return []

    def propose(self, proposing: Proposing) -> Offspring:
        raise NotImplementedError


def test_threshold_takes_the_requests_strategy_but_not_a_multi_objective_one() -> None:
    assert threshold.strategy_for(None) is STRATEGIES.get(EVOLUTION)
    assert threshold.strategy_for(AGING) is STRATEGIES.get(AGING)
    with pytest.raises(ValueError, match="strategy: must be one of"):
        threshold.strategy_for(NSGA2.name)  # the pareto objective's own, not a registered strategy
    STRATEGIES.register(_FrontSampler())
    try:
        with pytest.raises(ValueError, match=r"^strategy: front_sampler ranks by error, latency and arena together; "
                                             r"it runs under objective pareto$"):
            threshold.strategy_for("front_sampler")
    finally:
        STRATEGIES.unregister("front_sampler")


def test_pareto_evolves_by_nsga2_whatever_else_is_asked() -> None:
    assert pareto.strategy_for(None) is pareto.strategy_for(NSGA2.name) is NSGA2
    assert NSGA2.multi_objective and NSGA2.inherits and not NSGA2.one_parent
    with pytest.raises(ValueError, match=r"^strategy: objective pareto evolves its population by NSGA-II "
                                         r"\(strategy nsga2\); got 'aging'$"):
        pareto.strategy_for(AGING)


# -- ranking and promotion ---------------------------------------------------------------------------------------


def test_threshold_ranks_and_promotes_by_the_lowest_penalty() -> None:
    assert threshold.ranked(RUNG) == [11, 12, 14, 13, 15]
    assert threshold.promoted(RUNG, started=6, eta=3) == [11, 12]
    tied = [Contender(2, Objectives(0.5, 1, 1), slot=1), Contender(1, Objectives(0.5, 9, 9), slot=1),
            Contender(3, Objectives(0.5, 0, 0), slot=0)]
    assert threshold.ranked(tied) == [3, 1, 2], "ties: the lower slot, then the lower id"


def test_pareto_ranks_by_front_then_crowding_and_promotes_the_ends_of_the_front() -> None:
    assert pareto.ranked(RUNG) == [11, 13, 12, 14, 15]
    assert pareto.promoted(RUNG, started=6, eta=3) == [11, 13], "the fast one goes on though two are more accurate"
    assert pareto.promoted(RUNG, started=9, eta=3) == [11, 13, 12]
    assert pareto.promoted(RUNG[:1], started=5, eta=2) == [11]
    assert pareto.ranked(list(reversed(RUNG))) == pareto.ranked(RUNG), "the tie-break is the slot, not the order"


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 3)), min_size=1, max_size=12),
       st.integers(1, 14), st.integers(2, 4))
def test_threshold_promotes_exactly_as_successive_halving_always_has(
        errors_and_slots: list[tuple[int, int]], started: int, eta: int) -> None:
    contenders = [Contender(100 + i, Objectives(e / 5, 1.0, 1), slot=s) for i, (e, s) in enumerate(errors_and_slots)]
    assert threshold.promoted(contenders, started, eta) == promoted(
        [RungResult(c.id, c.objectives.error, c.slot) for c in contenders], started, eta)
    ranked = threshold.ranked(contenders)
    assert threshold.promoted(contenders, started, eta) == ranked[: len(threshold.promoted(contenders, started, eta))]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(*[st.integers(0, 4)] * 3), min_size=1, max_size=12), st.integers(2, 4))
def test_pareto_promotes_whole_fronts_first(points: list[tuple[int, int, int]], eta: int) -> None:
    contenders = [Contender(i, Objectives(*p), slot=i) for i, p in enumerate(points)]
    started = len(points)
    chosen = pareto.promoted(contenders, started, eta)
    assert len(chosen) == max(1, started // eta) and len(set(chosen)) == len(chosen)
    ranks = pareto_ranks(points)
    worst_chosen = max(ranks[i] for i in chosen)
    assert all(ranks[i] >= worst_chosen for i in range(started) if i not in chosen), "no better rank is left behind"


# -- finalists --------------------------------------------------------------------------------------------------


def test_threshold_trains_its_one_lowest_penalty_the_first_of_equals() -> None:
    assert threshold.finalists(RUNG, {}) == [11]
    tied = [Contender(7, Objectives(0.2, 1, 1), slot=0), Contender(5, Objectives(0.2, 1, 1), slot=3)]
    assert threshold.finalists(tied, {}) == [5]
    assert threshold.finalists([], {}) == []


def test_pareto_trains_front_members_spread_along_latency() -> None:
    assert pareto.finalists(RUNG, {"final_front": 2}) == [13, 11], "the fastest and the slowest of the front"
    assert pareto.finalists(RUNG, {"final_front": 5}) == [13, 12, 11], "the whole front, never a dominated member"
    assert pareto.finalists(RUNG, {"final_front": 1}) == [11], "one: the lowest error"
    assert pareto.finalists([], {"final_front": 5}) == []


def test_pareto_finalists_are_reproducible_and_from_the_front() -> None:
    rng = random.Random(3)
    contenders = [Contender(i, Objectives(rng.random(), 0.3 + 3 * rng.random(), rng.randrange(10**5)),
                            slot=i % 4) for i in range(60)]
    chosen = pareto.finalists(contenders, {"final_front": DEFAULT_FINAL_FRONT})
    assert len(chosen) == DEFAULT_FINAL_FRONT
    by_id = {c.id: c for c in contenders}
    front = {contenders[i].id for i in non_dominated([c.objectives.point for c in contenders])}
    assert len(front) > DEFAULT_FINAL_FRONT and set(chosen) <= front
    latencies = [by_id[i].objectives.predicted_latency_s for i in chosen]
    assert latencies == sorted(latencies)
    assert pareto.finalists(rng.sample(contenders, len(contenders)), {"final_front": 5}) == chosen
