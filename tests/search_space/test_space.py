"""The search space: default bounds, overrides, membership, the minimal parent, random genomes."""

from __future__ import annotations

import dataclasses
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space.genome import Block, Genome
from search_space.space import (
    DEFAULT_SPACE,
    IntRange,
    SearchSpace,
    in_search_space,
    minimal_parent,
    random_genome,
    space_violations,
)
from tests.search_space.strategies import genomes


def block(**changes: object) -> Block:
    base = {"expand_filters": 16, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 16}
    base.update(changes)
    return Block(**base)  # type: ignore[arg-type]


def genome(input_size: int = 40, head_filters: int = 8, blocks: tuple[Block, ...] | None = None) -> Genome:
    return Genome(input_size=input_size, head_filters=head_filters, blocks=blocks or (block(), block()))


def test_default_space_is_the_issue_space() -> None:
    s = DEFAULT_SPACE
    assert s.input_sizes() == list(range(32, 65, 2))
    assert (s.num_blocks.low, s.num_blocks.high) == (2, 20)
    assert (s.kernel_size.low, s.kernel_size.high, s.kernel_size.step) == (2, 12, 1)
    assert (s.expand_filters.low, s.expand_filters.high, s.expand_filters.step) == (8, 256, 8)
    assert (s.filters.low, s.filters.high, s.filters.step) == (8, 64, 4)
    assert (s.head_filters.low, s.head_filters.high, s.head_filters.step) == (4, 32, 2)
    assert (s.input_size.step) == 2
    assert set(s.strides) == {1, 2}
    assert set(s.activations) == {"relu6", "hard_swish"}


def test_int_range_contains_integers_only() -> None:
    r = IntRange(8, 64, 4)
    assert 8 in r and 64 in r and 9 in r  # an interval, not a grid of steps
    assert 7 not in r and 65 not in r
    assert 8.0 not in r and True not in IntRange(0, 2) and "8" not in r
    with pytest.raises(ValueError, match="low 5 is above high 4"):
        IntRange(5, 4)
    with pytest.raises(ValueError, match="step must be at least 1"):
        IntRange(1, 4, 0)


@pytest.mark.parametrize("size", [32, 33, 46, 47, 64])
def test_any_integer_inside_a_range_is_admissible(size: int) -> None:
    g = genome(blocks=(block(expand_filters=9, kernel_size=11, filters=63), block()))
    assert in_search_space(g)
    odd = genome(input_size=size)
    assert in_search_space(odd) == (size % 2 == 0)


def test_space_violations_names_every_field_outside_the_space() -> None:
    g = genome(
        input_size=30,
        head_filters=33,
        blocks=(block(kernel_size=1, expand_filters=300, filters=4), block(), block(stride=1, activation="hard_swish")),
    )
    space = SearchSpace(activations=("relu6",))
    problems = space_violations(g, space)
    fields = [p.split(":")[0] for p in problems]
    assert fields == [
        "input_size",
        "head_filters",
        "blocks[0].kernel_size",
        "blocks[0].expand_filters",
        "blocks[0].filters",
        "blocks[2].activation",
    ]
    assert "input_size: 30 is not in [32, 64] and even" in problems
    assert not in_search_space(g, space)


def test_odd_input_size_is_outside_an_even_space_and_inside_an_odd_one() -> None:
    g = genome(input_size=33)
    assert space_violations(g) == ["input_size: 33 is not in [32, 64] and even"]
    assert in_search_space(g, SearchSpace(even_input_size=False))


def test_block_count_bounds() -> None:
    two = genome()
    many = genome(blocks=tuple([block()] * 2 + [block(stride=1)] * 19))
    assert in_search_space(two) and not in_search_space(many)
    assert space_violations(many) == ["blocks: 21 blocks is not in [2, 20]"]
    narrow = SearchSpace(num_blocks=IntRange(3, 5))
    assert space_violations(two, narrow) == ["blocks: 2 blocks is not in [3, 5]"]


def test_stride_outside_a_space_without_stride_1() -> None:
    g = genome(blocks=(block(), block(), block(stride=1)))
    assert space_violations(g, SearchSpace(strides=(2,))) == ["blocks[2].stride: 1 is not one of [2]"]


# -- overrides ---------------------------------------------------------------------------


def test_from_overrides_merges_into_the_defaults() -> None:
    s = SearchSpace.from_overrides({"input_size": {"low": 40, "high": 48}, "activations": ["relu6"]})
    assert s.input_size == IntRange(40, 48, 2)
    assert s.input_sizes() == [40, 42, 44, 46, 48]
    assert s.activations == ("relu6",)
    assert s.filters == DEFAULT_SPACE.filters
    assert SearchSpace.from_overrides(None) == SearchSpace.from_overrides({}) == DEFAULT_SPACE
    assert SearchSpace.from_overrides({"even_input_size": False}).even_input_size is False


def test_to_dict_round_trips_through_from_overrides() -> None:
    s = SearchSpace.from_overrides({"kernel_size": {"low": 3, "high": 7, "step": 2}, "strides": [2, 1]})
    assert SearchSpace.from_overrides(s.to_dict()) == s
    assert DEFAULT_SPACE.to_dict()["expand_filters"] == {"low": 8, "high": 256, "step": 8}


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"depth": 3}, "search_space.depth: is not a search-space field"),
        ({"filters": 16}, "search_space.filters: must be an object with low, high and optional step"),
        ({"filters": {"low": 16, "max": 32}}, "search_space.filters: must be an object"),
        ({"filters": {"low": "16"}}, "search_space.filters.low: must be an integer"),
        ({"filters": {"low": True}}, "search_space.filters.low: must be an integer"),
        ({"filters": {"low": 70}}, "search_space.filters: low 70 is above high 64"),
        ({"filters": {"step": 0}}, "search_space.filters: step must be at least 1"),
        ({"filters": {"low": 0}}, "search_space.filters: [0, 64] must lie within [1, 4096]"),
        ({"expand_filters": {"high": 5000}}, "search_space.expand_filters: [8, 5000] must lie within [1, 4096]"),
        ({"input_size": {"low": -4}}, "search_space.input_size: [-4, 64] must lie within"),
        ({"kernel_size": {"high": 99}}, "search_space.kernel_size: [2, 99] must lie within"),
        ({"num_blocks": {"low": 1, "high": 1}}, "search_space.num_blocks: high must be at least 2"),
        ({"num_blocks": {"high": 300}}, "search_space.num_blocks: [2, 300] must lie within"),
        ({"input_size": {"low": 33, "high": 33}}, "search_space.input_size: the range holds no even size"),
        ({"strides": [1]}, "search_space.strides: must include 2"),
        ({"strides": [2, 3]}, "search_space.strides: 3 is not one of [1, 2]"),
        ({"strides": "12"}, "search_space.strides: must be a list"),
        ({"activations": []}, "search_space.activations: must be a non-empty subset"),
        ({"activations": ["relu6", "gelu"]}, "search_space.activations: 'gelu' is not one of ['relu6', 'hard_swish']"),
        ({"even_input_size": "yes"}, "search_space.even_input_size: must be true or false"),
    ],
)
def test_bad_overrides_name_the_field(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError) as info:
        SearchSpace.from_overrides(overrides)
    assert str(info.value).startswith(message)


# -- minimal parent ------------------------------------------------------------------------


def test_minimal_parent_of_the_default_space() -> None:
    p = minimal_parent()
    assert p == minimal_parent(DEFAULT_SPACE)
    assert in_search_space(p)
    assert p.input_size == 32 and p.head_filters == 4
    assert len(p.blocks) == 2 and all(b.stride == 2 for b in p.blocks)
    assert all((b.expand_filters, b.filters, b.kernel_size) == (8, 8, 3) for b in p.blocks)


def test_minimal_parent_follows_the_space() -> None:
    s = SearchSpace.from_overrides(
        {
            "num_blocks": {"low": 4, "high": 8},
            "input_size": {"low": 41, "high": 60},
            "filters": {"low": 12, "high": 20},
            "expand_filters": {"low": 24, "high": 48},
            "head_filters": {"low": 6, "high": 8},
            "kernel_size": {"low": 5, "high": 9},
            "activations": ["hard_swish"],
        }
    )
    p = minimal_parent(s)
    assert in_search_space(p, s)
    assert p.input_size == 42 and p.head_filters == 6
    assert [b.stride for b in p.blocks] == [2, 2, 1, 1]
    assert {(b.expand_filters, b.kernel_size, b.activation, b.filters) for b in p.blocks} == {
        (24, 5, "hard_swish", 12)
    }


def test_minimal_parent_kernel_clamps_to_a_small_kernel_range() -> None:
    assert minimal_parent(SearchSpace(kernel_size=IntRange(1, 2))).blocks[0].kernel_size == 2
    only_stride2 = minimal_parent(SearchSpace(num_blocks=IntRange(3, 4), strides=(2,)))
    assert [b.stride for b in only_stride2.blocks] == [2, 2, 2]


@settings(max_examples=100, deadline=None)
@given(
    st.integers(2, 12).flatmap(lambda lo: st.tuples(st.just(lo), st.integers(lo, 20))),
    st.integers(16, 60).flatmap(lambda lo: st.tuples(st.just(lo), st.integers(lo + 1, 64))),
    st.booleans(),
)
def test_minimal_parent_is_inside_any_space(blocks: tuple[int, int], inputs: tuple[int, int], even: bool) -> None:
    s = SearchSpace(num_blocks=IntRange(*blocks), input_size=IntRange(*inputs), even_input_size=even)
    p = minimal_parent(s)
    assert in_search_space(p, s)
    assert len(p.blocks) == max(blocks[0], 2)
    assert p.input_size == s.input_sizes()[0]


# -- random genomes -------------------------------------------------------------------------


def test_random_genome_is_seeded_and_inside_the_space() -> None:
    a = [random_genome(random.Random(7)) for _ in range(3)]
    assert a[0] == a[1] == a[2]
    rng = random.Random(11)
    pool = [random_genome(rng) for _ in range(300)]
    assert all(in_search_space(g) for g in pool)
    assert len({g.canonical() for g in pool}) == 300
    assert {len(g.blocks) for g in pool} >= {2, 20}


def test_random_genome_in_a_narrow_space() -> None:
    s = SearchSpace.from_overrides({"num_blocks": {"low": 3, "high": 3}, "strides": [2], "activations": ["relu6"]})
    rng = random.Random(0)
    for _ in range(20):
        g = random_genome(rng, s)
        assert in_search_space(g, s)
        assert [b.stride for b in g.blocks] == [2, 2, 2]


@settings(max_examples=200, deadline=None)
@given(genomes())
def test_strategy_draws_genomes_inside_the_default_space(g: Genome) -> None:
    assert in_search_space(g)
    assert space_violations(g) == []


def test_search_space_is_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_SPACE.strides = (1,)  # type: ignore[misc]


@pytest.mark.parametrize(("overrides", "message"), [
    ({"strides": [1, 2.0]}, r"strides: 2\.0 is not one of \[1, 2\]"),
    ({"strides": [1, True]}, r"strides: True is not one of"),
    ({"strides": [2, 2]}, r"strides: values must be distinct"),
    ({"strides": [1, 2] * 3}, r"strides: at most 2 values \(got 6\)"),
    ({"activations": ["relu6", 1]}, r"activations: 1 is not one of"),
])
def test_list_overrides_are_exactly_typed_and_bounded(overrides, message):
    with pytest.raises(ValueError, match=message):
        SearchSpace.from_overrides(overrides)
