"""Search strategies: random sampling and regularized (aging) evolution, as pure functions."""

from __future__ import annotations

import collections
import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space.constraints import LATENCY, REJECTED_OVER_THRESHOLD
from search_space.cost import genome_flops
from search_space.genome import Genome
from search_space.mutation import ChildGenerationError, Mutation
from search_space.space import DEFAULT_SPACE, IntRange, in_search_space, minimal_parent, random_genome
from search_space.strategies import (
    AGING,
    AGING_ATTEMPTS_PER_CHILD,
    EVOLUTION,
    RANDOM,
    RANDOM_ATTEMPTS_PER_CHILD,
    RANDOM_SAMPLE_ACTION,
    STRATEGIES,
    Member,
    aging_children,
    aging_population,
    random_children,
    tournament,
)
from testkit.limits import flops_only
from tests.search_space.test_mutation import FROZEN_PARENT, diff_kind, frozen_space

BASE_FLOPS = 13_400_000

# Only head_filters varies: random_genome draws one of five genomes, heads 4..8.
HEADS_SPACE = frozen_space(head_filters=IntRange(4, 8, 2))
HEADS = {h: FROZEN_PARENT.replace(head_filters=h) for h in range(4, 9)}
HEADS_THRESHOLD = genome_flops(HEADS[6])
"""Admits heads 4, 5 and 6; heads 7 and 8 are over it."""


def test_strategy_names() -> None:
    assert STRATEGIES.names() == ("evolution", "random", "aging") == (EVOLUTION, RANDOM, AGING)
    assert STRATEGIES.default == EVOLUTION


# -- random_children --------------------------------------------------------------------------


def test_random_children_respect_the_threshold() -> None:
    threshold = BASE_FLOPS
    off = random_children(DEFAULT_SPACE, 4, flops_only(threshold), random.Random(0))
    assert len({c.genome for c in off.children}) == 4
    for c in off.children:
        assert c.flops == genome_flops(c.genome) <= threshold
        assert in_search_space(c.genome)
        assert (c.action, c.parent_id) == (RANDOM_SAMPLE_ACTION, None) == ("random sample", None)
    assert off.rejected, "most uniform draws of the default space are over 13.4 MFlops"
    for r in off.rejected:
        assert r.flops == genome_flops(r.genome) > threshold
        assert (r.constraint, r.action, r.parent_id) == (LATENCY, RANDOM_SAMPLE_ACTION, None)
        assert r.reason == f"{REJECTED_OVER_THRESHOLD}: {r.flops} > {threshold} flops"
    assert off.attempts == len(off.children) + len(off.rejected)  # no repeats in so large a space
    assert random_children(DEFAULT_SPACE, 4, flops_only(threshold), random.Random(0)) == off


def test_random_children_under_the_smallest_multiplier_with_the_default_attempts() -> None:
    # about 870 draws per child fit 0.25 x 13.4 MFlops (0.115 % of uniform draws)
    threshold = BASE_FLOPS // 4
    off = random_children(DEFAULT_SPACE, 2, flops_only(threshold), random.Random(1))
    assert len(off.children) == 2 and all(c.flops <= threshold for c in off.children)
    assert off.attempts > 50 * 2, "spawn_children's default would not have been enough"


def test_random_children_record_each_rejected_genome_once() -> None:
    off = random_children(HEADS_SPACE, 3, flops_only(HEADS_THRESHOLD), random.Random(0))
    assert {c.genome for c in off.children} == {HEADS[4], HEADS[5], HEADS[6]}
    assert off.attempts > 5, "five genomes are drawn again and again"
    assert sorted(r.genome.head_filters for r in off.rejected) == [7, 8]


def test_random_children_skip_seen_hashes_without_recording_them() -> None:
    seen = frozenset({HEADS[4].hash(), HEADS[5].hash(), HEADS[8].hash()})
    off = random_children(HEADS_SPACE, 1, flops_only(HEADS_THRESHOLD), random.Random(0), seen=seen)
    assert [c.genome for c in off.children] == [HEADS[6]]
    assert {r.genome for r in off.rejected} <= {HEADS[7]}
    with pytest.raises(ChildGenerationError) as info:
        random_children(HEADS_SPACE, 2, flops_only(HEADS_THRESHOLD), random.Random(0), seen=seen, max_attempts=200)
    err = info.value
    assert [c.genome for c in err.children] == [HEADS[6]]
    assert [r.genome for r in err.rejected] == [HEADS[7]]
    assert err.attempts == 200
    assert "found 1 of 2 children" in str(err) and "random samples" in str(err)


def test_seen_may_hold_canonical_strings_hashes_or_both() -> None:
    for seen in (
        frozenset({HEADS[4].canonical(), HEADS[5].canonical()}),
        frozenset({HEADS[4].hash(), HEADS[5].hash()}),
        frozenset({HEADS[4].canonical(), HEADS[5].hash()}),
    ):
        off = random_children(HEADS_SPACE, 1, flops_only(HEADS_THRESHOLD), random.Random(0), seen=seen)
        assert [c.genome for c in off.children] == [HEADS[6]]


def test_random_children_give_up_after_bounded_attempts() -> None:
    with pytest.raises(ChildGenerationError) as info:
        random_children(HEADS_SPACE, 1, flops_only(0), random.Random(0))
    err = info.value
    assert err.attempts == RANDOM_ATTEMPTS_PER_CHILD * 1
    assert err.children == () and {r.genome for r in err.rejected} == set(HEADS.values())
    with pytest.raises(ValueError, match="n_children: must be at least 1"):
        random_children(HEADS_SPACE, 0, flops_only(HEADS_THRESHOLD), random.Random(0))


# -- aging_population and tournament ---------------------------------------------------------------


def members(n: int, seed: int = 0) -> list[Member]:
    """``n`` members with distinct random genomes and penalties, ``order`` 0..n-1, ids 100+order."""
    rng = random.Random(seed)
    genomes: dict[Genome, None] = {}
    while len(genomes) < n:
        genomes[random_genome(rng)] = None
    return [Member(id=100 + i, genome=g, penalty=rng.random(), order=i) for i, g in enumerate(genomes)]


def test_aging_population_keeps_the_most_recent_in_order() -> None:
    history = members(10)
    shuffled = random.Random(1).sample(history, len(history))
    best = min(history, key=lambda m: m.penalty)
    population = aging_population(shuffled, 4)
    assert population == history[-4:]
    assert [m.order for m in population] == [6, 7, 8, 9]
    assert aging_population(shuffled, 10) == aging_population(shuffled, 50) == history
    assert aging_population([], 3) == []
    if best.order < 6:
        assert best not in population, "aging removes the oldest however good"


def test_aging_population_argument_errors() -> None:
    history = members(3)
    with pytest.raises(ValueError, match="size: must be at least 1"):
        aging_population(history, 0)
    twin = Member(id=7, genome=history[0].genome, penalty=0.0, order=history[1].order)
    with pytest.raises(ValueError, match="share order 1"):
        aging_population([*history, twin], 2)


def test_tournament_over_everything_is_the_best_and_draws_nothing() -> None:
    population = members(8)
    best = min(population, key=lambda m: m.penalty)
    for size in (8, 9, 100):
        rng = random.Random(0)
        assert tournament(population, size, rng) == best
        assert rng.random() == random.Random(0).random()


def test_tournament_of_one_is_a_uniform_pick() -> None:
    population = members(5)
    rng = random.Random(0)
    counts = collections.Counter(tournament(population, 1, rng).id for _ in range(2000))
    assert set(counts) == {m.id for m in population}
    assert all(abs(c - 400) < 80 for c in counts.values()), counts


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 12).flatmap(lambda n: st.tuples(st.just(n), st.integers(1, n))), st.integers(0, 2**32 - 1))
def test_tournament_returns_the_best_of_a_sample_of_distinct_members(n_and_size: tuple[int, int], seed: int) -> None:
    n, size = n_and_size
    population = members(n, seed % 50)
    winner = tournament(population, size, random.Random(seed))
    assert winner in population
    # a member wins only over size - 1 others, all worse: the size - 1 worst never win
    rank = sorted(population, key=lambda m: m.penalty).index(winner)
    assert rank <= n - size


def test_tournament_ties_go_to_the_younger_and_nan_loses() -> None:
    g = minimal_parent()
    old, young, nan = Member(1, g, 0.5, order=3), Member(2, g, 0.5, order=9), Member(3, g, math.nan, order=10)
    worse = Member(4, g, 0.7, order=11)
    assert tournament([old, young, worse], 3, random.Random(0)) == young
    assert tournament([young, old], 2, random.Random(0)) == young
    assert tournament([nan, worse], 2, random.Random(0)) == worse


def test_tournament_argument_errors() -> None:
    with pytest.raises(ValueError, match="population: must hold at least one member"):
        tournament([], 3, random.Random(0))
    with pytest.raises(ValueError, match="sample_size: must be at least 1"):
        tournament(members(2), 0, random.Random(0))


# -- aging_children ---------------------------------------------------------------------------


@pytest.mark.parametrize("mutation", ["step", "resample"])
def test_aging_children_are_one_mutation_of_a_population_member(mutation: str) -> None:
    population = members(10, seed=2)
    by_id = {m.id: m for m in population}
    threshold = sorted(genome_flops(m.genome) for m in population)[5]
    off = aging_children(population, 3, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(0), mutation)  # type: ignore[arg-type]
    assert len({c.genome for c in off.children}) == 8
    for c in off.children:
        assert c.parent_id in by_id
        parent = by_id[c.parent_id].genome
        assert c.genome != parent and in_search_space(c.genome)
        assert c.flops == genome_flops(c.genome) <= threshold
        diff_kind(parent, Mutation(c.genome, c.action))  # the action names the one change
    assert off.rejected, "half the population is over the threshold already"
    for r in off.rejected:
        assert r.parent_id in by_id and r.constraint == LATENCY and r.flops > threshold
        diff_kind(by_id[r.parent_id].genome, Mutation(r.genome, r.action))
    assert len({r.genome for r in off.rejected}) == len(off.rejected)
    again = aging_children(population, 3, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(0), mutation)  # type: ignore[arg-type]
    assert again == off


def test_aging_children_of_a_tournament_over_everything_all_come_from_the_best() -> None:
    population = members(6, seed=4)
    best = min(population, key=lambda m: m.penalty)
    off = aging_children(population, 6, DEFAULT_SPACE, 5, flops_only(10**12), random.Random(0))
    assert {c.parent_id for c in off.children} == {best.id}
    assert off.rejected == ()


def test_aging_children_use_many_parents_with_a_small_sample() -> None:
    population = members(10, seed=5)
    off = aging_children(population, 2, DEFAULT_SPACE, 12, flops_only(10**12), random.Random(0))
    parents = {c.parent_id for c in off.children}
    assert len(parents) > 2
    worst = max(population, key=lambda m: m.penalty)
    assert worst.id not in parents, "the worst member loses every tournament of two distinct members"


def test_aging_children_skip_seen_hashes() -> None:
    # from head 6, resample reaches heads 4, 5, 7 and 8
    space = HEADS_SPACE
    parent = Member(1, HEADS[6], 0.1, order=0)
    seen = frozenset({HEADS[4].hash(), HEADS[7].hash()})
    off = aging_children([parent], 1, space, 2, flops_only(10**12), random.Random(0), "resample", seen=seen)
    assert {c.genome for c in off.children} == {HEADS[5], HEADS[8]}
    assert all(c.parent_id == 1 for c in off.children)
    with pytest.raises(ChildGenerationError) as info:
        aging_children([parent], 1, space, 3, flops_only(10**12), random.Random(0), "resample", seen=seen)
    assert info.value.attempts == AGING_ATTEMPTS_PER_CHILD * 3
    assert "found 2 of 3 children" in str(info.value)


def test_aging_children_give_up_when_nothing_fits() -> None:
    population = members(4, seed=6)
    with pytest.raises(ChildGenerationError) as info:
        aging_children(population, 2, DEFAULT_SPACE, 3, flops_only(0), random.Random(0), max_attempts=30)
    err = info.value
    assert err.attempts == 30 and err.children == ()
    assert err.rejected and all(r.parent_id in {m.id for m in population} for r in err.rejected)
    assert "tournament winners" in str(err)


def test_aging_children_argument_errors() -> None:
    population = members(3)
    with pytest.raises(ValueError, match="population: must hold at least one member"):
        aging_children([], 2, DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0))
    with pytest.raises(ValueError, match="sample_size: must be at least 1"):
        aging_children(population, 0, DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0))
    with pytest.raises(ValueError, match="n_children: must be at least 1"):
        aging_children(population, 2, DEFAULT_SPACE, 0, flops_only(10**9), random.Random(0))
    with pytest.raises(ValueError, match="mutation: must be one of step, resample"):
        aging_children(population, 2, DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0), "wide")  # type: ignore[arg-type]
    outside = [Member(1, minimal_parent().replace(input_size=30), 0.0, order=0)]
    with pytest.raises(ValueError, match="parent is outside the search space: input_size: 30"):
        aging_children(outside, 1, DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0))
