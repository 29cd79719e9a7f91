"""Mutation R_m and child generation under a Flops threshold."""

from __future__ import annotations

import collections
import dataclasses
import random
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space.constraints import LATENCY, REJECTED_OVER_THRESHOLD
from search_space.cost import genome_flops
from search_space.genome import Block, Genome
from search_space.mutation import (
    ACTION_KINDS,
    ChildGenerationError,
    Mutation,
    distinct_children,
    mutate,
    spawn_children,
)
from search_space.reaches import REACHES
from search_space.space import DEFAULT_SPACE, IntRange, SearchSpace, in_search_space, minimal_parent, random_genome
from testkit.limits import flops_only
from tests.search_space.strategies import genomes

BLOCK_PARAMS = ("kernel_size", "filters", "expand_filters", "activation", "stride")


def block(**changes: object) -> Block:
    base = {"expand_filters": 16, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 16}
    base.update(changes)
    return Block(**base)  # type: ignore[arg-type]


def diff_kind(parent: Genome, m: Mutation, space: SearchSpace = DEFAULT_SPACE) -> str:
    """Classify the change from ``parent`` to ``m.child`` and check it is exactly what ``m.action`` says.

    Returns the action kind (one of ACTION_KINDS); fails the test if the child differs from the
    parent in more than the one place the action names.
    """
    child = m.child
    if child.input_size != parent.input_size:
        assert child.replace(input_size=parent.input_size) == parent
        assert m.action == f"input_size {parent.input_size}->{child.input_size}"
        return "input_size"
    if child.head_filters != parent.head_filters:
        assert child.replace(head_filters=parent.head_filters) == parent
        assert m.action == f"head_filters {parent.head_filters}->{child.head_filters}"
        return "head_filters"
    if len(child.blocks) == len(parent.blocks) + 1:
        match = re.fullmatch(r"add_block at (\d+)", m.action)
        assert match, m.action
        at = int(match.group(1))
        assert 1 <= at <= len(parent.blocks)
        assert child.blocks[:at] + child.blocks[at + 1 :] == parent.blocks
        stride = 1 if 1 in space.strides else 2
        # the inserted block is a copy of the block before it, at stride 1
        assert child.blocks[at] == dataclasses.replace(parent.blocks[at - 1], stride=stride)
        return "add_block"
    if len(child.blocks) == len(parent.blocks) - 1:
        match = re.fullmatch(r"remove_block at (\d+)", m.action)
        assert match, m.action
        at = int(match.group(1))
        assert parent.blocks[:at] + parent.blocks[at + 1 :] == child.blocks
        return "remove_block"
    assert len(child.blocks) == len(parent.blocks)
    changed = [
        (i, name)
        for i, (a, b) in enumerate(zip(parent.blocks, child.blocks, strict=True))
        for name in BLOCK_PARAMS
        if getattr(a, name) != getattr(b, name)
    ]
    assert len(changed) == 1, (m.action, changed)
    i, name = changed[0]
    old, new = getattr(parent.blocks[i], name), getattr(child.blocks[i], name)
    assert m.action == f"blocks[{i}].{name} {old}->{new}"
    return f"block.{name}"


def frozen_space(**changes: object) -> SearchSpace:
    """A space where nothing can move except what ``changes`` opens up."""
    values: dict[str, object] = {
        "input_size": IntRange(32, 32, 2),
        "num_blocks": IntRange(2, 2),
        "kernel_size": IntRange(3, 3),
        "expand_filters": IntRange(16, 16, 8),
        "filters": IntRange(16, 16, 4),
        "head_filters": IntRange(8, 8, 2),
        "strides": (2,),
        "activations": ("relu6",),
    }
    values.update(changes)
    return SearchSpace(**values)  # type: ignore[arg-type]


FROZEN_PARENT = Genome(input_size=32, head_filters=8, blocks=(block(), block()))

# For each kind: the space that opens only that action, the parent, and every child it may give.
ONLY_ACTION = {
    "input_size": (
        frozen_space(input_size=IntRange(32, 64, 2)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(input_size=34)},
    ),
    "head_filters": (
        frozen_space(head_filters=IntRange(4, 32, 2)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(head_filters=6), FROZEN_PARENT.replace(head_filters=10)},
    ),
    "add_block": (
        frozen_space(num_blocks=IntRange(2, 3)),
        FROZEN_PARENT,
        # strides are (2,) here, so the copy keeps stride 2
        {FROZEN_PARENT.replace(blocks=(block(), block(), block()))},
    ),
    "remove_block": (
        frozen_space(num_blocks=IntRange(2, 3)),
        FROZEN_PARENT.replace(blocks=(block(), block(filters=16), block())),
        {FROZEN_PARENT},
    ),
    "block.kernel_size": (
        frozen_space(kernel_size=IntRange(2, 12)),
        FROZEN_PARENT,
        {
            FROZEN_PARENT.replace(blocks=(block(kernel_size=k), block()))
            for k in (2, 4)
        }
        | {FROZEN_PARENT.replace(blocks=(block(), block(kernel_size=k))) for k in (2, 4)},
    ),
    "block.filters": (
        frozen_space(filters=IntRange(8, 64, 4)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(blocks=(block(filters=f), block())) for f in (12, 20)}
        | {FROZEN_PARENT.replace(blocks=(block(), block(filters=f))) for f in (12, 20)},
    ),
    "block.expand_filters": (
        frozen_space(expand_filters=IntRange(8, 256, 8)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(blocks=(block(expand_filters=e), block())) for e in (8, 24)}
        | {FROZEN_PARENT.replace(blocks=(block(), block(expand_filters=e))) for e in (8, 24)},
    ),
    "block.activation": (
        frozen_space(activations=("relu6", "hard_swish")),
        FROZEN_PARENT,
        {
            FROZEN_PARENT.replace(blocks=(block(activation="hard_swish"), block())),
            FROZEN_PARENT.replace(blocks=(block(), block(activation="hard_swish"))),
        },
    ),
    "block.stride": (
        frozen_space(strides=(1, 2), num_blocks=IntRange(3, 3)),
        FROZEN_PARENT.replace(blocks=(block(), block(stride=1), block())),
        # the two stride-2 blocks are the minimum, so only the stride-1 block can flip
        {FROZEN_PARENT.replace(blocks=(block(), block(), block()))},
    ),
}


def test_only_action_covers_every_kind() -> None:
    assert set(ONLY_ACTION) == set(ACTION_KINDS)


@pytest.mark.parametrize("kind", ACTION_KINDS)
def test_each_action_kind_alone(kind: str) -> None:
    space, parent, expected = ONLY_ACTION[kind]
    assert in_search_space(parent, space)
    seen = set()
    for seed in range(60):
        m = mutate(parent, space, random.Random(seed))
        assert diff_kind(parent, m, space) == kind
        assert m.child in expected, (m.action, m.child.canonical())
        assert in_search_space(m.child, space)
        seen.add(m.child)
    assert seen == expected


def test_add_block_inserts_a_stride_1_copy_after_the_source() -> None:
    parent = Genome(
        input_size=40,
        head_filters=8,
        blocks=(block(filters=12), block(stride=1, filters=12, kernel_size=5, expand_filters=40), block(filters=24)),
    )
    seen_at = set()
    for seed in range(200):
        m = mutate(parent, DEFAULT_SPACE, random.Random(seed))
        if diff_kind(parent, m) != "add_block":
            continue
        at = int(m.action.split()[-1])
        seen_at.add(at)
        assert m.child.blocks[at] == dataclasses.replace(parent.blocks[at - 1], stride=1)
        assert len(m.child.blocks) == 4
    assert seen_at == {1, 2, 3}


def test_every_kind_occurs_and_each_child_differs_by_exactly_its_action() -> None:
    rng = random.Random(2024)
    kinds: collections.Counter[str] = collections.Counter()
    for _ in range(3000):
        parent = random_genome(rng)
        m = mutate(parent, DEFAULT_SPACE, rng)
        kinds[diff_kind(parent, m)] += 1
    assert set(kinds) == set(ACTION_KINDS)


def test_kinds_are_drawn_uniformly_not_weighted_by_depth() -> None:
    # 3 stride-2 blocks, 17 blocks in all: every kind is possible, and block edits outnumber
    # the other actions 17 to 1; the kind is still drawn uniformly.
    blocks = tuple(block(stride=2 if i in (0, 5, 10) else 1, filters=16 + 4 * (i % 3)) for i in range(17))
    parent = Genome(input_size=40, head_filters=8, blocks=blocks)
    rng = random.Random(5)
    n = 9000
    counts = collections.Counter(diff_kind(parent, mutate(parent, DEFAULT_SPACE, rng)) for _ in range(n))
    assert set(counts) == set(ACTION_KINDS)
    for kind in ACTION_KINDS:
        assert abs(counts[kind] - n / len(ACTION_KINDS)) < 150, counts


# -- steps ----------------------------------------------------------------------------------


STEPS = {"input_size": 2, "head_filters": 2, "kernel_size": 1, "filters": 4, "expand_filters": 8}


def test_natural_steps_in_the_default_space() -> None:
    rng = random.Random(99)
    for _ in range(3000):
        parent = random_genome(rng)
        m = mutate(parent, DEFAULT_SPACE, rng)
        kind = diff_kind(parent, m)
        if kind in ("input_size", "head_filters"):
            assert abs(getattr(m.child, kind) - getattr(parent, kind)) == STEPS[kind]
        elif kind in ("block.kernel_size", "block.filters", "block.expand_filters"):
            name = kind.removeprefix("block.")
            old, new = (int(v) for v in m.action.split()[-1].split("->"))
            assert abs(new - old) == STEPS[name], m.action


def test_steps_at_the_range_edges_stay_inside() -> None:
    space = SearchSpace()
    parent = Genome(
        input_size=64,
        head_filters=32,
        blocks=(
            block(kernel_size=12, filters=64, expand_filters=256),
            block(kernel_size=2, filters=8, expand_filters=8),
        ),
    )
    moves: dict[str, set[str]] = collections.defaultdict(set)
    for seed in range(400):
        m = mutate(parent, space, random.Random(seed))
        assert in_search_space(m.child, space)
        moves[diff_kind(parent, m, space)].add(m.action)
    assert moves["input_size"] == {"input_size 64->62"}
    assert moves["head_filters"] == {"head_filters 32->30"}
    assert moves["block.kernel_size"] == {"blocks[0].kernel_size 12->11", "blocks[1].kernel_size 2->3"}
    assert moves["block.filters"] == {"blocks[0].filters 64->60", "blocks[1].filters 8->12"}
    assert moves["block.expand_filters"] == {"blocks[0].expand_filters 256->248", "blocks[1].expand_filters 8->16"}


def test_a_step_that_overshoots_both_ways_falls_back_to_one_unit() -> None:
    space = frozen_space(filters=IntRange(8, 10, 4))
    parent = FROZEN_PARENT.replace(blocks=(block(filters=9), block(filters=9)))
    children = {mutate(parent, space, random.Random(s)).child for s in range(80)}
    assert {c.blocks[0].filters for c in children if c.blocks[1].filters == 9} == {8, 10}
    assert {c.blocks[1].filters for c in children if c.blocks[0].filters == 9} == {8, 10}


def test_an_input_step_that_overshoots_moves_to_the_nearest_admissible_size() -> None:
    space = frozen_space(input_size=IntRange(32, 36, 8))
    parent = FROZEN_PARENT.replace(input_size=34)
    sizes = {mutate(parent, space, random.Random(s)).child.input_size for s in range(40)}
    assert len(sizes) == 1 and sizes <= {32, 36}


def test_input_size_stays_even_with_an_odd_step() -> None:
    space = frozen_space(input_size=IntRange(32, 64, 3))
    sizes = {mutate(FROZEN_PARENT, space, random.Random(s)).child.input_size for s in range(40)}
    assert sizes == {34}


# -- constraints ----------------------------------------------------------------------------


def test_never_fewer_than_two_stride2_blocks() -> None:
    parent = Genome(
        input_size=40,
        head_filters=8,
        blocks=(block(stride=1, filters=16), block(), block(stride=1), block(), block(stride=1)),
    )
    kinds: collections.Counter[str] = collections.Counter()
    for seed in range(1500):
        m = mutate(parent, DEFAULT_SPACE, random.Random(seed))
        kind = diff_kind(parent, m)
        kinds[kind] += 1
        assert sum(b.stride == 2 for b in m.child.blocks) >= 2
        if kind == "remove_block":
            assert parent.blocks[int(m.action.split()[-1])].stride == 1
        if kind == "block.stride":
            assert m.action.endswith("1->2")
    assert kinds["remove_block"] > 0 and kinds["block.stride"] > 0


def test_a_third_stride2_block_may_be_removed_or_flipped() -> None:
    parent = Genome(input_size=40, head_filters=8, blocks=(block(), block(), block()))
    actions = {mutate(parent, DEFAULT_SPACE, random.Random(s)).action for s in range(600)}
    assert {"remove_block at 0", "remove_block at 1", "remove_block at 2"} <= actions
    assert {"blocks[0].stride 2->1", "blocks[1].stride 2->1", "blocks[2].stride 2->1"} <= actions


def test_block_count_bounds_are_respected() -> None:
    space = SearchSpace(num_blocks=IntRange(3, 5))
    low = Genome(input_size=40, head_filters=8, blocks=(block(), block(), block(stride=1)))
    high = low.replace(blocks=(*low.blocks, block(stride=1), block(stride=1)))
    low_kinds = {diff_kind(low, mutate(low, space, random.Random(s)), space) for s in range(500)}
    high_kinds = {diff_kind(high, mutate(high, space, random.Random(s)), space) for s in range(500)}
    assert "add_block" in low_kinds and "remove_block" not in low_kinds
    assert "remove_block" in high_kinds and "add_block" not in high_kinds


def test_minimal_parent_cannot_lose_a_block() -> None:
    parent = minimal_parent()
    for seed in range(300):
        m = mutate(parent, DEFAULT_SPACE, random.Random(seed))
        assert len(m.child.blocks) >= 2
        # both blocks are the two stride-2 blocks every genome needs
        assert diff_kind(parent, m) not in ("remove_block", "block.stride")


def test_parent_outside_the_space_is_refused() -> None:
    parent = Genome(input_size=30, head_filters=8, blocks=(block(), block()))
    with pytest.raises(ValueError, match=r"parent is outside the search space: input_size: 30"):
        mutate(parent, DEFAULT_SPACE, random.Random(0))


def test_no_possible_mutation_is_an_error() -> None:
    with pytest.raises(ValueError, match="no mutation is possible"):
        mutate(FROZEN_PARENT, frozen_space(), random.Random(0))


def test_mutation_is_deterministic_for_a_seed() -> None:
    parent = random_genome(random.Random(3))

    def chain(seed: int) -> list[tuple[str, str]]:
        rng, g, out = random.Random(seed), parent, []
        for _ in range(50):
            m = mutate(g, DEFAULT_SPACE, rng)
            out.append((m.action, m.child.canonical()))
            g = m.child
        return out

    assert chain(1) == chain(1)
    assert chain(1) != chain(2)


def test_mutation_does_not_touch_the_global_random_state() -> None:
    random.seed(0)
    expected = random.random()
    random.seed(0)
    mutate(minimal_parent(), DEFAULT_SPACE, random.Random(1))
    assert random.random() == expected


@settings(max_examples=300, deadline=None)
@given(genomes(), st.integers(min_value=0, max_value=2**32 - 1))
def test_every_mutation_is_a_valid_different_genome_inside_the_space(parent: Genome, seed: int) -> None:
    m = mutate(parent, DEFAULT_SPACE, random.Random(seed))
    assert isinstance(m.child, Genome)
    assert m.child != parent
    assert in_search_space(m.child, DEFAULT_SPACE)
    assert Genome.from_dict(m.child.to_dict()) == m.child  # passes validation from its JSON form
    diff_kind(parent, m)


@st.composite
def narrowed_spaces(draw: st.DrawFn) -> SearchSpace:
    def sub(r: IntRange) -> IntRange:
        low = draw(st.integers(r.low, r.high))
        high = draw(st.integers(low, min(r.high, low + 3 * r.step)))
        return IntRange(low, high, r.step)

    inputs = 2 * draw(st.integers(16, 31))
    return SearchSpace(
        input_size=IntRange(inputs, draw(st.integers(inputs, 64)), 2),
        num_blocks=IntRange(draw(st.integers(2, 4)), draw(st.integers(4, 6))),
        kernel_size=sub(DEFAULT_SPACE.kernel_size),
        expand_filters=sub(DEFAULT_SPACE.expand_filters),
        filters=sub(DEFAULT_SPACE.filters),
        head_filters=sub(DEFAULT_SPACE.head_filters),
        strides=draw(st.sampled_from([(1, 2), (2,)])),
        activations=draw(st.sampled_from([("relu6",), ("hard_swish",), ("relu6", "hard_swish")])),
    )


@settings(max_examples=200, deadline=None)
@given(narrowed_spaces().flatmap(lambda s: st.tuples(st.just(s), genomes(s))), st.integers(0, 2**32 - 1))
def test_mutation_stays_inside_narrowed_spaces(space_and_parent: tuple[SearchSpace, Genome], seed: int) -> None:
    space, parent = space_and_parent
    try:
        m = mutate(parent, space, random.Random(seed))
    except ValueError as exc:
        # only a space with every field pinned admits no move at all
        assert "no mutation is possible" in str(exc)
        return
    assert m.child != parent
    assert in_search_space(m.child, space)
    diff_kind(parent, m, space)


# -- spawn_children -----------------------------------------------------------------------------


def test_spawn_children_without_rejection() -> None:
    parent = random_genome(random.Random(1))
    off = spawn_children(parent, DEFAULT_SPACE, 8, flops_only(10**12), random.Random(0))
    assert len(off.children) == 8
    assert off.rejected == ()
    assert len({c.genome for c in off.children}) == 8
    assert off.attempts >= 8
    for c in off.children:
        assert c.flops == genome_flops(c.genome)
        assert c.genome != parent and in_search_space(c.genome)
        assert c.action


def test_spawn_children_rejects_over_threshold_and_records_them() -> None:
    parent = random_genome(random.Random(4))
    threshold = genome_flops(parent)  # about half of the children grow, half shrink
    off = spawn_children(parent, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(0))
    assert len(off.children) == 8
    assert len({c.genome for c in off.children}) == 8
    assert all(c.flops <= threshold for c in off.children)
    assert off.rejected, "a threshold at the parent's flops rejects some children"
    for r in off.rejected:
        assert (r.constraint, r.reason) == (LATENCY, f"flops_over_threshold: {r.flops} > {threshold} flops")
        assert r.reason.startswith(REJECTED_OVER_THRESHOLD)
        assert r.flops == genome_flops(r.genome) > threshold
        assert r.genome != parent and in_search_space(r.genome)
        assert r.action
    assert len({r.genome for r in off.rejected}) == len(off.rejected), "each rejected genome is recorded once"
    assert not {r.genome for r in off.rejected} & {c.genome for c in off.children}
    assert off.attempts >= len(off.children) + len(off.rejected)


def test_a_child_exactly_at_the_threshold_is_accepted() -> None:
    space, parent, expected = ONLY_ACTION["input_size"]
    (only_child,) = expected
    flops = genome_flops(only_child)
    off = spawn_children(parent, space, 1, flops_only(flops), random.Random(0))
    assert [c.genome for c in off.children] == [only_child]
    with pytest.raises(ChildGenerationError) as info:
        spawn_children(parent, space, 1, flops_only(flops - 1), random.Random(0))
    assert [r.genome for r in info.value.rejected] == [only_child]


def test_spawn_children_gives_up_after_bounded_attempts() -> None:
    parent = random_genome(random.Random(2))
    with pytest.raises(ChildGenerationError) as info:
        spawn_children(parent, DEFAULT_SPACE, 8, flops_only(0), random.Random(0))
    err = info.value
    assert err.attempts == 50 * 8
    assert err.children == ()
    assert err.rejected and all(r.flops > 0 and r.constraint == LATENCY for r in err.rejected)
    assert "found 0 of 8 children under 0 flops after 400 mutations" in str(err)
    assert parent.canonical() in str(err)

    with pytest.raises(ChildGenerationError) as info:
        spawn_children(parent, DEFAULT_SPACE, 8, flops_only(0), random.Random(0), max_attempts=5)
    assert info.value.attempts == 5
    assert "after 5 mutations" in str(info.value)


def test_spawn_children_gives_up_when_too_few_distinct_children_exist() -> None:
    space, parent, expected = ONLY_ACTION["head_filters"]
    assert len(expected) == 2
    with pytest.raises(ChildGenerationError) as info:
        spawn_children(parent, space, 3, flops_only(10**12), random.Random(0))
    assert {c.genome for c in info.value.children} == expected
    assert info.value.rejected == ()
    assert "found 2 of 3" in str(info.value)


def test_spawn_children_is_deterministic_for_a_seed() -> None:
    parent = random_genome(random.Random(8))
    threshold = genome_flops(parent)
    a = spawn_children(parent, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(42))
    b = spawn_children(parent, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(42))
    c = spawn_children(parent, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(43))
    assert a == b
    assert a != c


def test_spawn_children_argument_errors() -> None:
    with pytest.raises(ValueError, match="n_children: must be at least 1"):
        spawn_children(minimal_parent(), DEFAULT_SPACE, 0, flops_only(10**9), random.Random(0))
    with pytest.raises(ValueError, match="outside the search space"):
        spawn_children(minimal_parent().replace(input_size=30), DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0))


def test_child_generation_error_still_builds_from_a_message() -> None:
    err = ChildGenerationError("nothing found")
    assert str(err) == "nothing found"
    assert (err.children, err.rejected, err.attempts) == ((), (), 0)
    assert isinstance(err, RuntimeError)


def test_a_genome_rejected_again_is_recorded_once() -> None:
    # head_filters 8 -> 6 or 10 only; the threshold admits 6, so every draw of 10 is a rejection
    space, parent, _ = ONLY_ACTION["head_filters"]
    smaller, larger = parent.replace(head_filters=6), parent.replace(head_filters=10)
    threshold = genome_flops(smaller)
    assert genome_flops(larger) > threshold
    with pytest.raises(ChildGenerationError) as info:
        spawn_children(parent, space, 2, flops_only(threshold), random.Random(0), max_attempts=40)
    err = info.value
    assert err.attempts == 40
    assert [c.genome for c in err.children] == [smaller]
    assert [(r.genome, r.flops, r.reason) for r in err.rejected] == [
        (larger, genome_flops(larger), f"flops_over_threshold: {genome_flops(larger)} > {threshold} flops")
    ]
    assert [r.action for r in err.rejected] == ["head_filters 8->10"]


def test_distinct_children_counts_what_spawning_can_find():
    space = SearchSpace()
    parent = minimal_parent(space)
    n = distinct_children(parent, space)
    assert n == 14
    offspring = spawn_children(parent, space, n, flops_only(10**12), random.Random(0), max_attempts=10_000)
    assert len({c.genome for c in offspring.children}) == n
    with pytest.raises(ChildGenerationError):
        spawn_children(parent, space, n + 1, flops_only(10**12), random.Random(0), max_attempts=10_000)


def test_distinct_children_under_a_threshold():
    space = SearchSpace()
    parent = minimal_parent(space)
    fits = distinct_children(parent, space, flops_only(200_000))
    assert 0 < fits < distinct_children(parent, space)
    offspring = spawn_children(parent, space, fits, flops_only(200_000), random.Random(1), max_attempts=10_000)
    assert all(c.flops <= 200_000 for c in offspring.children)
    with pytest.raises(ChildGenerationError):
        spawn_children(parent, space, fits + 1, flops_only(200_000), random.Random(1), max_attempts=10_000)
    assert distinct_children(parent, space, flops_only(100_000)) == 0  # below the parent, nothing one step away fits


# -- mutation reach: step and resample --------------------------------------------------------


def test_mutation_reaches() -> None:
    assert REACHES.names() == ("step", "resample") and REACHES.default == "step"


PINNED_STEP_CHAIN = [
    "blocks[1].activation relu6->hard_swish",
    "input_size 32->34",
    "blocks[1].kernel_size 3->4",
    "add_block at 1",
    "blocks[0].kernel_size 3->2",
    "blocks[2].kernel_size 4->3",
    "blocks[0].kernel_size 2->3",
    "blocks[1].filters 8->12",
    "blocks[1].filters 12->16",
    "remove_block at 1",
    "blocks[1].activation hard_swish->relu6",
    "blocks[0].activation relu6->hard_swish",
]
"""Twelve mutations from the minimal parent with ``random.Random(0)``, recorded before ``mutation`` existed."""


@pytest.mark.parametrize("reach", [(), ("step",)])
def test_step_gives_the_genomes_it_gave_before_reach_existed(reach: tuple[str, ...]) -> None:
    rng, g, actions = random.Random(0), minimal_parent(), []
    for _ in range(len(PINNED_STEP_CHAIN)):
        m = mutate(g, DEFAULT_SPACE, rng, *reach)  # type: ignore[arg-type]
        actions.append(m.action)
        g = m.child
    assert actions == PINNED_STEP_CHAIN
    assert g.canonical() == "i34_h4/e8_k3_s2_hs_f8/e8_k3_s2_r6_f8"


def test_step_is_the_default_draw_for_draw() -> None:
    parents = random.Random(11)
    for seed in range(300):
        parent = random_genome(parents)
        a, b = random.Random(seed), random.Random(seed)
        assert mutate(parent, DEFAULT_SPACE, a, "step") == mutate(parent, DEFAULT_SPACE, b)
        assert a.random() == b.random(), "the same number of draws"
        if seed < 20:
            assert distinct_children(parent, DEFAULT_SPACE, flops_only(3_000_000), "step") == distinct_children(
                parent, DEFAULT_SPACE, flops_only(3_000_000))
    parent = random_genome(random.Random(8))
    threshold = genome_flops(parent)
    limits = flops_only(threshold)
    assert spawn_children(parent, DEFAULT_SPACE, 8, limits, random.Random(42), mutation="step") == spawn_children(
        parent, DEFAULT_SPACE, 8, limits, random.Random(42)
    )


# For each numeric kind: the space that opens only that action (narrow ranges), the parent, every child resample gives.
RESAMPLE_ONLY = {
    "input_size": (
        frozen_space(input_size=IntRange(32, 44, 2)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(input_size=s) for s in (34, 36, 38, 40, 42, 44)},
    ),
    "head_filters": (
        frozen_space(head_filters=IntRange(4, 12, 2)),
        FROZEN_PARENT,
        # every integer of the range, not only the multiples of the step
        {FROZEN_PARENT.replace(head_filters=h) for h in (4, 5, 6, 7, 9, 10, 11, 12)},
    ),
    "block.kernel_size": (
        frozen_space(kernel_size=IntRange(2, 7)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(blocks=(block(kernel_size=k), block())) for k in (2, 4, 5, 6, 7)}
        | {FROZEN_PARENT.replace(blocks=(block(), block(kernel_size=k))) for k in (2, 4, 5, 6, 7)},
    ),
    "block.filters": (
        frozen_space(filters=IntRange(8, 24, 4)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(blocks=(block(filters=f), block())) for f in range(8, 25) if f != 16}
        | {FROZEN_PARENT.replace(blocks=(block(), block(filters=f))) for f in range(8, 25) if f != 16},
    ),
    "block.expand_filters": (
        frozen_space(expand_filters=IntRange(10, 20, 8)),
        FROZEN_PARENT,
        {FROZEN_PARENT.replace(blocks=(block(expand_filters=e), block())) for e in range(10, 21) if e != 16}
        | {FROZEN_PARENT.replace(blocks=(block(), block(expand_filters=e))) for e in range(10, 21) if e != 16},
    ),
}


@pytest.mark.parametrize("kind", sorted(RESAMPLE_ONLY))
def test_resample_draws_every_other_value_of_the_range(kind: str) -> None:
    space, parent, expected = RESAMPLE_ONLY[kind]
    assert in_search_space(parent, space)
    assert distinct_children(parent, space, mutation="resample") == len(expected)
    seen = set()
    for seed in range(400):
        m = mutate(parent, space, random.Random(seed), "resample")
        assert diff_kind(parent, m, space) == kind
        assert m.child in expected, (m.action, m.child.canonical())
        seen.add(m.child)
    assert seen == expected


@pytest.mark.parametrize("kind", ["add_block", "remove_block", "block.activation", "block.stride"])
def test_resample_leaves_structural_actions_as_they_are(kind: str) -> None:
    space, parent, _ = ONLY_ACTION[kind]
    for seed in range(30):
        assert mutate(parent, space, random.Random(seed), "resample") == mutate(parent, space, random.Random(seed))


def test_resample_reaches_the_whole_default_range_from_the_minimal_parent() -> None:
    space, parent = DEFAULT_SPACE, minimal_parent()
    rng = random.Random(3)
    reached: dict[str, set[int]] = collections.defaultdict(set)
    for _ in range(2500):
        m = mutate(parent, space, rng, "resample")
        kind = diff_kind(parent, m, space)
        if kind in ("input_size", "head_filters"):
            reached[kind].add(getattr(m.child, kind))
        elif kind in ("block.kernel_size", "block.filters", "block.expand_filters"):
            reached[kind].add(int(m.action.split("->")[1]))
    assert reached["input_size"] == set(space.input_sizes()) - {parent.input_size}
    assert reached["head_filters"] == set(range(5, 33))
    assert reached["block.kernel_size"] == set(range(2, 13)) - {3}
    # one move goes far beyond one step (filters ±4, expand ±8 under "step")
    assert min(reached["block.filters"]) <= 10 and max(reached["block.filters"]) >= 60
    assert min(reached["block.expand_filters"]) <= 12 and max(reached["block.expand_filters"]) >= 240
    # and every value is an outcome: 16 inputs, 28 heads, 2 insertions, per block 10 + 56 + 248 + 1
    assert distinct_children(parent, space, mutation="resample") == 16 + 28 + 2 + 2 * (10 + 56 + 248 + 1)
    assert distinct_children(parent, space) == 14


@settings(max_examples=150, deadline=None)
@given(narrowed_spaces().flatmap(lambda s: st.tuples(st.just(s), genomes(s))), st.integers(0, 2**32 - 1))
def test_resample_stays_inside_narrowed_spaces(space_and_parent: tuple[SearchSpace, Genome], seed: int) -> None:
    space, parent = space_and_parent
    try:
        m = mutate(parent, space, random.Random(seed), "resample")
    except ValueError as exc:
        assert "no mutation is possible" in str(exc)
        return
    assert m.child != parent
    assert in_search_space(m.child, space)
    assert Genome.from_dict(m.child.to_dict()) == m.child
    diff_kind(parent, m, space)


def test_spawn_children_with_resample() -> None:
    parent = minimal_parent()
    threshold = 1_000_000
    off = spawn_children(parent, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(0), mutation="resample")
    assert len({c.genome for c in off.children}) == 8
    assert all(c.flops <= threshold and in_search_space(c.genome) and c.parent_id is None for c in off.children)
    assert all(r.flops > threshold and r.parent_id is None for r in off.rejected)
    for c in off.children:
        diff_kind(parent, Mutation(c.genome, c.action))


def test_an_unknown_reach_is_refused() -> None:
    with pytest.raises(ValueError, match="mutation: must be one of step, resample"):
        mutate(minimal_parent(), DEFAULT_SPACE, random.Random(0), "wide")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mutation: must be one of step, resample"):
        spawn_children(minimal_parent(), DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0), mutation="wide")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mutation: must be one of step, resample"):
        distinct_children(minimal_parent(), DEFAULT_SPACE, mutation="wide")  # type: ignore[arg-type]
