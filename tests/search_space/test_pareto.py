"""Non-dominated sorting, crowding, NSGA-II selection and the hypervolume (search_space.pareto), checked by hand,
against moocore and by properties."""

from __future__ import annotations

import collections
import itertools
import math
import random
from collections.abc import Sequence

import moocore
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space.arena import predicted_arena_bytes
from search_space.cost import genome_flops
from search_space.devices import STM32F746G_DISCO, DeviceProfile, flops_threshold
from search_space.pareto import (
    Objectives,
    ObjectiveSpace,
    binary_tournament,
    crowding_distances,
    dominates,
    front_spread,
    genome_objectives,
    hypervolume,
    non_dominated,
    pareto_fronts,
    pareto_ranks,
    selection_order,
    standings,
    survivor_selection,
)
from search_space.space import random_genome

# Three fronts by hand: a, b, c trade off; d is dominated by each of them; e by everything.
A, B, C, D, E = (1, 2, 3), (2, 1, 3), (3, 3, 1), (3, 3, 3), (4, 4, 4)
KNOWN = [A, B, C, D, E]


def random_points(rng: random.Random, n: int, d: int = 3, grid: int | None = None) -> list[tuple[float, ...]]:
    """``n`` points in [0, 1)^d; on a grid of ``grid`` values per axis (many ties) when given."""
    if grid:
        return [tuple(rng.randrange(grid) / grid for _ in range(d)) for _ in range(n)]
    return [tuple(rng.random() for _ in range(d)) for _ in range(n)]


def hypervolume_by_inclusion_exclusion(points: Sequence[Sequence[float]], ref: tuple[float, ...]) -> float:
    """The union of the boxes [p, ref] by inclusion-exclusion (exponential: a handful of points only)."""
    inside = [p for p in points if all(v < r for v, r in zip(p, ref, strict=True))]
    total = 0.0
    for k in range(1, len(inside) + 1):
        for subset in itertools.combinations(inside, k):
            corner = [max(axis) for axis in zip(*subset, strict=True)]
            total += (-1) ** (k + 1) * math.prod(r - c for r, c in zip(ref, corner, strict=True))
    return total


# -- dominance and fronts ---------------------------------------------------------------------------------------


def test_dominance_is_no_worse_everywhere_and_better_somewhere() -> None:
    assert dominates(A, D) and dominates(B, D) and dominates(C, D) and dominates(D, E)
    assert not dominates(D, A) and not dominates((1, 9, 9), A)
    assert not dominates(A, A), "equal points dominate neither"
    assert not dominates(A, B) and not dominates(B, A)
    assert dominates((0.1, 5), (math.nan, 5)), "NaN counts as +inf"


def test_a_known_set_sorts_into_its_three_fronts() -> None:
    assert pareto_fronts(KNOWN) == [[0, 1, 2], [3], [4]]
    assert pareto_ranks(KNOWN) == [0, 0, 0, 1, 2]
    assert non_dominated(KNOWN) == [0, 1, 2]
    assert pareto_fronts([]) == [] and non_dominated([]) == []


def test_equal_points_share_a_rank_and_nan_is_worst() -> None:
    assert pareto_ranks([(1, 1), (1, 1), (2, 2), (math.nan, 0)]) == [0, 0, 1, 0]
    assert pareto_ranks([(0.5, 0.5), (math.nan, 0.5)]) == [0, 1]


def test_points_of_different_lengths_are_refused() -> None:
    with pytest.raises(ValueError, match="same number"):
        pareto_fronts([(1, 2), (1, 2, 3)])
    with pytest.raises(ValueError, match="same number"):
        pareto_fronts([()])


# -- crowding ---------------------------------------------------------------------------------------------------


def test_crowding_ends_are_infinite_and_inner_members_sum_their_neighbours_gaps() -> None:
    points = [(1, 5), (2, 4), (3, 3), (4, 1)]
    # first objective: range 3, both inner members 2/3; second: range 4, (2,4) has 5-3 = 2, (3,3) has 4-1 = 3
    assert crowding_distances(points, [0, 1, 2, 3]) == pytest.approx([math.inf, 2 / 3 + 2 / 4, 2 / 3 + 3 / 4, math.inf])
    assert crowding_distances(points, [3, 1, 0]) == [math.inf, 1.0 + 1.0, math.inf], "in the front's order"


def test_small_fronts_are_all_ends_and_a_shared_objective_adds_nothing() -> None:
    assert crowding_distances([(1, 2)], [0]) == [math.inf]
    assert crowding_distances([(1, 2), (2, 1)], [0, 1]) == [math.inf, math.inf]
    shared = [(1, 7), (2, 7), (4, 7)]
    assert crowding_distances(shared, [0, 1, 2]) == [math.inf, 1.0, math.inf]
    assert crowding_distances([(1, 1)] * 3, [0, 1, 2]) == [0.0, 0.0, 0.0], "duplicates: no end, no gap"


# -- selection --------------------------------------------------------------------------------------------------


def test_selection_order_is_rank_then_crowding_then_index() -> None:
    front = [(1, 5), (2, 4), (3, 3), (4, 1)]  # crowding inf, 1.17, 1.42, inf
    dominated = [(5, 5), (6, 6)]
    assert selection_order([*front, *dominated]) == [0, 3, 2, 1, 4, 5]
    assert selection_order([(1, 1), (1, 1), (1, 1)]) == [0, 1, 2], "full ties go to the lower index"
    assert standings([*front, *dominated]) == [0, 3, 2, 1, 4, 5]


def test_survivor_selection_takes_whole_fronts_then_the_most_isolated_of_the_last() -> None:
    pool = [(1, 5), (2, 4), (3, 3), (4, 1), (2, 6), (6, 2), (7, 7)]
    assert pareto_ranks(pool) == [0, 0, 0, 0, 1, 1, 2]
    assert survivor_selection(pool, 4) == [0, 3, 2, 1]
    assert sorted(survivor_selection(pool, 6)) == [0, 1, 2, 3, 4, 5]
    assert survivor_selection(pool, 3) == [0, 3, 2], "the front cut: its most crowded member goes"
    assert survivor_selection(pool, 100) == selection_order(pool) and survivor_selection(pool, 0) == []
    with pytest.raises(ValueError, match="size: must not be negative"):
        survivor_selection(pool, -1)


def test_binary_tournament_the_better_of_two_distinct_members_wins() -> None:
    rng = random.Random(0)
    standing = [2, 0, 3, 1]
    wins = collections.Counter(binary_tournament(standing, rng) for _ in range(6000))
    # of the 6 pairs the best wins 3, the second 2, the third 1, the worst none
    assert set(wins) == {0, 1, 3}
    assert [round(wins[i] / 1000) for i in (1, 3, 0)] == [3, 2, 1]
    rng = random.Random(5)
    assert binary_tournament([0], rng) == 0 and rng.random() == random.Random(5).random(), "one member: no draw"
    with pytest.raises(ValueError, match="at least one member"):
        binary_tournament([], rng)


def test_binary_tournament_is_reproducible_under_a_seed() -> None:
    standing = standings(random_points(random.Random(3), 20))
    first, again = random.Random(7), random.Random(7)
    draws = [binary_tournament(standing, first) for _ in range(50)]
    assert draws == [binary_tournament(standing, again) for _ in range(50)]
    assert len(set(draws)) > 5


# -- hypervolume ------------------------------------------------------------------------------------------------


def test_hypervolume_of_simple_boxes() -> None:
    ref = (1.0, 1.0, 1.0)
    assert hypervolume([(0.5, 0.5, 0.5)], ref) == 0.125
    assert hypervolume([(0, 0, 0)], ref) == 1.0
    # two boxes of 0.5 x 1 x 1 and 1 x 0.5 x 1 overlapping in 0.5 x 0.5 x 1
    assert hypervolume([(0.5, 0, 0), (0, 0.5, 0)], ref) == 0.75
    assert hypervolume([(0.5, 0.5, 0.5), (0.6, 0.6, 0.6)], ref) == 0.125, "a dominated point adds nothing"
    assert hypervolume([(0.5, 0.5, 0.5), (0.5, 0.5, 0.5)], ref) == 0.125
    assert hypervolume(KNOWN, (5, 5, 5)) == 38.0


def test_points_on_or_beyond_the_reference_add_nothing() -> None:
    ref = (1.0, 1.0, 1.0)
    assert hypervolume([(1.0, 0, 0), (0, 2, 0), (math.nan, 0, 0), (math.inf, 0, 0)], ref) == 0.0
    assert hypervolume([], ref) == 0.0


def test_hypervolume_in_one_two_and_four_objectives() -> None:
    assert hypervolume([(0.25,), (0.5,)], (1,)) == 0.75
    assert hypervolume([(1, 3), (2, 2), (3, 1)], (4, 4)) == 3 + 2 + 1
    points = random_points(random.Random(2), 6, d=4)
    assert hypervolume(points, (1, 1, 1, 1)) == pytest.approx(hypervolume_by_inclusion_exclusion(points, (1,) * 4))


def test_hypervolume_argument_errors() -> None:
    with pytest.raises(ValueError, match="finite number"):
        hypervolume([(0, 0)], (1, math.inf))
    with pytest.raises(ValueError, match="finite number"):
        hypervolume([], ())
    with pytest.raises(ValueError, match="2 objectives, but the reference has 3"):
        hypervolume([(0, 0)], (1, 1, 1))


@pytest.mark.parametrize("seed", range(6))
def test_hypervolume_equals_moocores_on_random_sets(seed: int) -> None:
    rng = random.Random(seed)
    for n, grid in ((1, None), (5, None), (40, None), (150, None), (60, 6), (200, 10)):
        points = random_points(rng, n, grid=grid)
        ref = tuple(0.7 + 0.5 * rng.random() for _ in range(3))  # some points beyond it
        expected = float(moocore.hypervolume(np.array(points), ref=np.array(ref)))
        assert math.isclose(hypervolume(points, ref), expected, rel_tol=1e-9, abs_tol=1e-12), (n, grid)


@pytest.mark.parametrize("seed", range(6))
def test_ranks_equal_moocores_on_random_sets(seed: int) -> None:
    rng = random.Random(100 + seed)
    for n, d, grid in ((30, 3, None), (120, 3, None), (80, 3, 4), (60, 2, 5)):
        points = random_points(rng, n, d=d, grid=grid)
        assert pareto_ranks(points) == moocore.pareto_rank(np.array(points)).tolist(), (n, d, grid)


small_sets = st.lists(st.tuples(*[st.integers(0, 6)] * 3), min_size=0, max_size=12)


@settings(max_examples=150, deadline=None)
@given(small_sets, st.tuples(*[st.integers(0, 6)] * 3))
def test_hypervolume_properties(points: list[tuple[int, ...]], extra: tuple[int, ...]) -> None:
    ref = (6, 6, 6)
    volume = hypervolume(points, ref)
    if len(points) <= 8:
        assert volume == pytest.approx(hypervolume_by_inclusion_exclusion(points, ref))
    assert hypervolume([points[i] for i in non_dominated(points)], ref) == pytest.approx(volume)
    assert hypervolume([*points, extra], ref) >= volume - 1e-12, "adding a point never loses volume"
    assert 0 <= volume <= 6**3


@settings(max_examples=150, deadline=None)
@given(small_sets)
def test_fronts_properties(points: list[tuple[int, ...]]) -> None:
    fronts = pareto_fronts(points)
    assert sorted(i for f in fronts for i in f) == list(range(len(points)))
    for k, front in enumerate(fronts):
        assert not any(dominates(points[i], points[j]) for i in front for j in front)
        if k:
            assert all(any(dominates(points[i], points[j]) for i in fronts[k - 1]) for j in front)
    order = selection_order(points)
    assert sorted(order) == list(range(len(points)))
    ranks = pareto_ranks(points)
    assert [ranks[i] for i in order] == sorted(ranks)
    if fronts and len(fronts[0]) <= 5:
        assert set(fronts[0]) <= set(survivor_selection(points, 5)), "elitism: a front that fits is kept whole"


# -- front_spread -----------------------------------------------------------------------------------------------


def test_front_spread_keeps_the_ends_and_spreads_by_ratios() -> None:
    # latencies 0.25, 0.3, 0.5, 0.9, 1.0, 2.0, 4.0: by ratios the middle of 0.25..4 is 1.0
    latencies = [4.0, 0.3, 0.25, 1.0, 2.0, 0.5, 0.9]
    points = [(1 - lat / 5, lat, 100) for lat in latencies]
    assert front_spread(points, 3) == [2, 3, 0]
    assert [latencies[i] for i in front_spread(points, 5)] == [0.25, 0.5, 1.0, 2.0, 4.0]
    assert front_spread(points, 2) == [2, 0]
    assert front_spread(points, 7) == front_spread(points, 50) == [2, 1, 5, 6, 3, 4, 0]
    assert front_spread(points, 1) == [0], "one finalist: the lowest error"
    assert front_spread([], 5) == []
    with pytest.raises(ValueError, match="k: must be at least 1"):
        front_spread(points, 0)


def test_front_spread_on_latency_itself_when_one_is_not_positive() -> None:
    points = [(0.5, -1.0, 0), (0.4, 0.0, 0), (0.3, 0.9, 0), (0.2, 3.0, 0)]
    assert front_spread(points, 3) == [0, 2, 3], "0.9 is farther from -1 and 3 than 0 is"


# -- the objectives of a pareto search and their space ---------------------------------------------------------


def test_genome_objectives_are_the_penalty_the_predicted_latency_and_the_arena() -> None:
    genome = random_genome(random.Random(4))
    o = genome_objectives(0.25, genome, STM32F746G_DISCO, "int8")
    assert o == Objectives(0.25, STM32F746G_DISCO.predicted_latency_s(genome_flops(genome)),
                           predicted_arena_bytes(genome, "int8"))
    assert o.point == (o.error, o.predicted_latency_s, float(o.predicted_arena_bytes))
    assert genome_objectives(0.25, genome, STM32F746G_DISCO, "fp32").predicted_arena_bytes > o.predicted_arena_bytes


def test_the_objective_space_of_a_run_normalises_to_shares_of_its_budgets() -> None:
    device = STM32F746G_DISCO
    threshold = flops_threshold(4.0)
    space = ObjectiveSpace.for_run(device, threshold)
    assert space.reference == Objectives(1.0, device.predicted_latency_s(threshold), device.sram_bytes)
    assert space.ideal == Objectives(0.0, device.intercept_s, 0)
    flops = threshold // 3
    error, latency_share, arena_share = space.normalised(
        Objectives(0.2, device.predicted_latency_s(flops), device.sram_bytes // 4))
    assert (error, arena_share) == (0.2, 0.25)
    assert latency_share == pytest.approx(flops / threshold, rel=1e-12), "on eq. 4, the latency axis is Flops"
    assert space.hypervolume([Objectives(0.5, device.predicted_latency_s(threshold // 2), device.sram_bytes // 2)]) \
        == pytest.approx(0.125)
    assert space.hypervolume([Objectives(0.1, device.intercept_s, device.sram_bytes + 1)]) == 0.0, "does not fit"
    faster = DeviceProfile("fast", 0.01, 0.1, device.sram_bytes, device.flash_bytes)
    assert ObjectiveSpace.for_run(faster, threshold).normalised(
        Objectives(0.2, faster.predicted_latency_s(flops), 0))[1] == pytest.approx(latency_share), \
        "the same share on another board"


def test_an_objective_space_needs_its_reference_above_its_ideal() -> None:
    with pytest.raises(ValueError, match="predicted_latency_s: the reference"):
        ObjectiveSpace(Objectives(0, 1.0, 0), Objectives(1, 1.0, 10))
    with pytest.raises(ValueError, match="error: the reference"):
        ObjectiveSpace(Objectives(0, 0, 0), Objectives(math.inf, 1, 1))


def test_hypervolume_by_generation_is_of_everything_up_to_each_generation() -> None:
    device = STM32F746G_DISCO
    space = ObjectiveSpace.for_run(device, flops_threshold(2.0))
    rng = random.Random(9)
    entries = [(g, Objectives(rng.random(), device.intercept_s + rng.random() * 1.4, rng.randrange(device.sram_bytes)))
               for g in (1, 1, 1, 2, 2, 4, 4, 4, 4) for _ in range(3)]
    volumes = space.hypervolume_by_generation(rng.sample(entries, len(entries)))
    assert [g for g, _ in volumes] == [1, 2, 4]
    for generation, volume in volumes:
        assert volume == pytest.approx(space.hypervolume(o for g, o in entries if g <= generation), rel=1e-12)
    assert [v for _, v in volumes] == sorted(v for _, v in volumes) and 0 < volumes[-1][1] <= 1
    assert space.hypervolume_by_generation([]) == []
