"""Which parent block each child block descends from (pure), over every kind of mutation."""

from __future__ import annotations

import random

from search_space.genome import Genome
from search_space.inheritance import block_sources
from search_space.mutation import mutate
from search_space.space import DEFAULT_SPACE, random_genome
from tests.search_space.test_mutation import FROZEN_PARENT, block


def test_equal_length_blocks_match_one_to_one() -> None:
    child = FROZEN_PARENT.replace(blocks=(block(), block(filters=12)))
    assert block_sources(FROZEN_PARENT, child) == (0, 1)


def test_an_added_block_is_fresh_and_the_rest_keep_their_parent_block() -> None:
    parent = Genome(input_size=32, head_filters=8, blocks=(block(filters=8), block(filters=12), block(filters=16)))
    child = parent.replace(blocks=(parent.blocks[0], parent.blocks[1], block(filters=20), parent.blocks[2]))
    assert block_sources(parent, child) == (0, 1, None, 2)


def test_after_a_removed_block_the_rest_shift_back() -> None:
    parent = Genome(input_size=32, head_filters=8, blocks=(block(filters=8), block(filters=12), block(filters=16)))
    child = parent.replace(blocks=(parent.blocks[0], parent.blocks[2]))
    assert block_sources(parent, child) == (0, 2)


def test_every_mutation_maps_each_unchanged_block_to_an_equal_parent_block() -> None:
    rng = random.Random(3)
    for _ in range(300):
        parent = random_genome(rng)
        child = mutate(parent, DEFAULT_SPACE, rng, mutation="resample").child
        sources = block_sources(parent, child)
        assert len(sources) == len(child.blocks)
        mapped = [s for s in sources if s is not None]
        assert mapped == sorted(set(mapped))  # order kept, no parent block used twice
        unchanged = sum(child.blocks[j] == parent.blocks[s] for j, s in enumerate(sources) if s is not None)
        # one mutation changes one block at most (added, removed or edited)
        assert unchanged >= min(len(parent.blocks), len(child.blocks)) - 1, (parent.canonical(), child.canonical())
