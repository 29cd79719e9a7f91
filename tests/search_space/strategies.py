"""Hypothesis strategies for genomes.

``genomes(space)`` draws genomes inside ``space`` field by field, so that a failing example
shrinks towards few blocks, small widths and the smallest input size.
"""

from __future__ import annotations

from hypothesis import strategies as st

from search_space.genome import MIN_STRIDE2_BLOCKS, Block, Genome
from search_space.space import DEFAULT_SPACE, IntRange, SearchSpace


def _ints(r: IntRange) -> st.SearchStrategy[int]:
    return st.integers(min_value=r.low, max_value=r.high)


def blocks_in(space: SearchSpace, stride: int | None = None) -> st.SearchStrategy[Block]:
    return st.builds(
        Block,
        expand_filters=_ints(space.expand_filters),
        kernel_size=_ints(space.kernel_size),
        stride=st.just(stride) if stride is not None else st.sampled_from(space.strides),
        activation=st.sampled_from(space.activations),
        filters=_ints(space.filters),
    )


@st.composite
def genomes(draw: st.DrawFn, space: SearchSpace = DEFAULT_SPACE) -> Genome:
    """A genome inside ``space``: at least two stride-2 blocks, every field inside its range."""
    n = draw(st.integers(min_value=max(space.num_blocks.low, MIN_STRIDE2_BLOCKS), max_value=space.num_blocks.high))
    forced = draw(
        st.lists(
            st.integers(min_value=0, max_value=n - 1),
            min_size=MIN_STRIDE2_BLOCKS,
            max_size=MIN_STRIDE2_BLOCKS,
            unique=True,
        )
    )
    blocks = tuple(draw(blocks_in(space, stride=2 if i in forced else None)) for i in range(n))
    return Genome(
        input_size=draw(st.sampled_from(space.input_sizes())),
        head_filters=draw(_ints(space.head_filters)),
        blocks=blocks,
    )
