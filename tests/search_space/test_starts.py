"""Where a run starts (search_space.starts, search_space.strategies.starting): networks near the threshold, a
population strategy's initial generations, and the admission of a sampled start."""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass, replace

import pytest

from search_space.constraints import Limits
from search_space.cost import genome_flops
from search_space.devices import STM32F746G_DISCO
from search_space.mutation import ChildGenerationError, distinct_children
from search_space.registry import resolve_parameters
from search_space.space import DEFAULT_SPACE, SearchSpace, in_search_space, minimal_parent, random_genome
from search_space.starts import (
    MINIMAL,
    SAMPLED,
    SAMPLED_START_DRAWS,
    band_floor,
    near_threshold,
    sampled_parent,
    start_rng,
)
from search_space.strategies import AGING, EVOLUTION, STRATEGIES, Admitting, Member, Proposing
from search_space.strategies.starting import SAMPLED_START_ACTION, initial_generation, start_admission, warm_action
from testkit.limits import flops_only

BASE_FLOPS = 13_400_000  # multiplier 1 on the STM32F746G-DISCO


def test_networks_lie_in_the_band_meet_every_constraint_and_are_distinct() -> None:
    for multiplier in (0.5, 1.0, 4.0):
        limits = Limits.on(STM32F746G_DISCO, int(multiplier * BASE_FLOPS))  # latency, sram and flash
        found = near_threshold(DEFAULT_SPACE, limits, 8, random.Random(3))
        assert len(found.networks) == found.in_band == 8
        assert len({g for g, _ in found.networks}) == 8
        for genome, flops in found.networks:
            assert flops == genome_flops(genome)
            assert band_floor(limits.flops_threshold) <= flops <= limits.flops_threshold
            assert limits.violation(genome) is None and in_search_space(genome)


def test_the_band_is_half_the_threshold_and_up() -> None:
    assert band_floor(1000) == 500 and band_floor(1001) == 501


def test_the_same_rng_draws_the_same_networks() -> None:
    limits = flops_only(BASE_FLOPS)
    first = near_threshold(DEFAULT_SPACE, limits, 5, random.Random(7))
    assert near_threshold(DEFAULT_SPACE, limits, 5, random.Random(7)) == first
    assert near_threshold(DEFAULT_SPACE, limits, 5, random.Random(8)) != first
    assert start_rng(1, 0.5).random() == start_rng(1, 0.5).random() != start_rng(1, 2.0).random()


def test_draws_are_bounded_and_the_band_widens_down_to_what_was_drawn() -> None:
    limits = flops_only(4 * BASE_FLOPS)  # about half the draws fit at x4, half of those in the band
    found = near_threshold(DEFAULT_SPACE, limits, 5, random.Random(4), max_draws=10)
    assert found.draws == 10 and found.in_band < 5
    # replayed: the band's feasible draws in the order drawn, then the rest of the feasible ones, most Flops first
    rng, feasible = random.Random(4), {}
    for _ in range(10):
        genome = random_genome(rng)
        if genome_flops(genome) <= limits.flops_threshold:
            feasible.setdefault(genome, genome_flops(genome))
    floor = band_floor(limits.flops_threshold)
    band = [(g, f) for g, f in feasible.items() if f >= floor]
    below = sorted(((g, f) for g, f in feasible.items() if f < floor), key=lambda gf: -gf[1])
    assert found.networks == tuple((band + below)[:5]) and found.in_band == len(band)
    assert len(found.networks) > found.in_band  # the band widened


def test_too_small_a_threshold_finds_nothing_within_the_draws() -> None:
    found = near_threshold(DEFAULT_SPACE, flops_only(1000), 2, random.Random(0), max_draws=500)
    assert found.networks == () and found.draws == 500
    assert found.shortfall(2, flops_only(1000)) == "found 0 of 2 networks under 1000 flops in 500 random draws of " \
        "the space"


def test_seen_genomes_are_not_drawn_again() -> None:
    limits = flops_only(4 * BASE_FLOPS)
    first = near_threshold(DEFAULT_SPACE, limits, 3, random.Random(2))
    seen = {first.networks[0][0].canonical(), first.networks[1][0].hash()}
    again = near_threshold(DEFAULT_SPACE, limits, 3, random.Random(2), seen=seen)
    assert first.networks[0] not in again.networks and first.networks[1] not in again.networks
    assert again.networks[0] == first.networks[2]


def test_an_evolution_runs_sampled_parent_is_reproducible_and_near_its_threshold() -> None:
    limits = Limits.on(STM32F746G_DISCO, 2 * BASE_FLOPS)
    parent = sampled_parent(DEFAULT_SPACE, limits, 5, 2.0)
    assert parent is not None and parent != minimal_parent()
    assert parent == near_threshold(DEFAULT_SPACE, limits, 1, start_rng(5, 2.0)).networks[0][0]
    assert band_floor(limits.flops_threshold) <= genome_flops(parent) <= limits.flops_threshold
    assert sampled_parent(DEFAULT_SPACE, flops_only(1000), 5, 2.0) is None


# -- a population strategy's initial generations --------------------------------------------------------------
@dataclass(frozen=True)
class History:
    held: Sequence[Member] = ()
    seen_genomes: frozenset[str] = frozenset()

    def members(self) -> Sequence[Member]:
        return self.held

    def seen(self) -> frozenset[str]:
        return self.seen_genomes


def proposing(start: str = MINIMAL, initial: Sequence[Member] = (), children: int = 4, threshold: int = BASE_FLOPS,
              seen: frozenset[str] = frozenset(), seed: int = 0) -> Proposing:
    params = resolve_parameters(STRATEGIES.get(AGING).parameters, {}, children)
    return Proposing(space=DEFAULT_SPACE, children=children, limits=flops_only(threshold), rng=random.Random(seed),
                     mutation="step", params=params, parent=minimal_parent(), history=History((), seen),
                     start=start, initial=initial)


def warm(n: int, threshold: int = BASE_FLOPS) -> list[Member]:
    rng, found = random.Random(4), []
    while len(found) < n:
        genome = random_genome(rng)
        if genome_flops(genome) <= threshold and genome not in [m.genome for m in found]:
            found.append(Member(id=500 + len(found), genome=genome, penalty=0.1 * len(found), order=len(found)))
    return found


def test_without_a_start_the_initial_generation_samples_the_space_as_before() -> None:
    from search_space.strategies.random_sampling import sample_generation
    assert initial_generation(proposing()) == sample_generation(proposing())


def test_a_sampled_initial_generation_is_near_the_threshold() -> None:
    offspring = initial_generation(proposing(SAMPLED, threshold=2 * BASE_FLOPS))
    assert len(offspring.children) == 4 and offspring.rejected == ()
    assert all(c.action == SAMPLED_START_ACTION and c.parent_id is None for c in offspring.children)
    assert all(BASE_FLOPS <= c.flops <= 2 * BASE_FLOPS for c in offspring.children)


def test_warm_members_come_first_then_the_start_fills_the_generation() -> None:
    known = warm(6)
    first = initial_generation(proposing(initial=known))
    assert [c.genome for c in first.children] == [m.genome for m in known[:4]]
    assert [c.action for c in first.children] == [warm_action(500 + i) for i in range(4)]
    held = frozenset(m.genome.canonical() for m in known[:4])
    second = initial_generation(proposing(SAMPLED, initial=known, seen=held))
    assert [c.genome for c in second.children[:2]] == [m.genome for m in known[4:]]
    assert [c.action for c in second.children[2:]] == [SAMPLED_START_ACTION] * 2
    assert len({c.genome for c in second.children}) == 4 and not held & {c.genome.canonical() for c in second.children}


def test_a_warm_member_over_the_limits_is_skipped() -> None:
    known = warm(2, threshold=4 * BASE_FLOPS)
    big = [m for m in known if genome_flops(m.genome) > BASE_FLOPS]
    offspring = initial_generation(proposing(initial=big, children=2))
    assert all(c.flops <= BASE_FLOPS for c in offspring.children)
    assert not {m.genome for m in big} & {c.genome for c in offspring.children}


def test_a_sampled_initial_generation_that_finds_too_few_fails() -> None:
    with pytest.raises(ChildGenerationError, match="sampled start: found 0 of 2 networks under 1000 flops"):
        initial_generation(proposing(SAMPLED, children=2, threshold=1000))


# -- admission ---------------------------------------------------------------------------------------------------
def admitting(multipliers: Sequence[float], children: int = 4, space: SearchSpace = DEFAULT_SPACE) -> Admitting:
    return Admitting(space=space, start=minimal_parent(space), children=children, mutation="step",
                     runs=[(m, Limits.on(STM32F746G_DISCO, int(m * BASE_FLOPS))) for m in multipliers])


def test_a_sampled_evolution_admits_each_runs_sampled_parent() -> None:
    strategy = STRATEGIES.get(EVOLUTION)
    a = admitting([0.5, 2.0])
    assert start_admission(strategy, a, SAMPLED, 5) == []
    for multiplier, limits in a.runs:
        parent = sampled_parent(DEFAULT_SPACE, limits, 5, multiplier)
        assert parent is not None and distinct_children(parent, DEFAULT_SPACE, limits) >= 4
    assert start_admission(strategy, a, MINIMAL, 5) == strategy.admission(a)


def test_a_sampled_start_that_finds_no_network_is_a_problem_of_start() -> None:
    tiny = replace(admitting([1.0]), runs=[(1.0, flops_only(1000))])
    assert start_admission(STRATEGIES.get(EVOLUTION), tiny, SAMPLED, 5) == [(("start",), (
        f"sampled: multiplier 1.0: no network under 1000 flops in {SAMPLED_START_DRAWS:,} random draws of the space; "
        "use start minimal"))]
    # aging's own admission comes first: not even the smallest network fits
    assert [loc for loc, _ in start_admission(STRATEGIES.get(AGING), tiny, SAMPLED, 5)] == [("flops_multipliers", 0)]


def test_a_sampled_parent_with_too_few_mutations_is_a_problem_of_start() -> None:
    problems = start_admission(STRATEGIES.get(EVOLUTION), admitting([2.0], children=100_000), SAMPLED, 5)
    assert [loc for loc, _ in problems] == [("start",)]
    assert "sampled: the parent drawn near the threshold: 100000 children per generation" in problems[0][1]


def test_a_population_strategy_needs_a_first_generation_near_each_threshold() -> None:
    aging = STRATEGIES.get(AGING)
    assert start_admission(aging, admitting([0.5, 4.0]), SAMPLED, 5) == []
    just_over_the_smallest = genome_flops(minimal_parent()) + 1000  # it fits; hardly a uniform draw does
    problems = start_admission(aging, replace(admitting([1.0]), runs=[(1.0, flops_only(just_over_the_smallest))]),
                               SAMPLED, 5)
    assert [loc for loc, _ in problems] == [("start",)]
    assert problems[0][1].startswith(f"sampled: multiplier 1.0: found 0 of 4 networks under {just_over_the_smallest} "
                                     "flops in 20,000 random draws of the space for a first generation of 4 children")
    assert start_admission(aging, replace(admitting([1.0]), runs=[(1.0, flops_only(just_over_the_smallest))]),
                           MINIMAL, 5) == []


def test_random_has_no_start_and_population_strategies_start_from_their_population() -> None:
    assert not STRATEGIES.get("random").has_start and STRATEGIES.get("random").no_start_reason
    assert STRATEGIES.get(AGING).start_size({"population": 12, "sample_size": 3}) == 12
    assert STRATEGIES.get(EVOLUTION).start_size({}) == 1
