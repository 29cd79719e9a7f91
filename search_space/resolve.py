"""Genome → resolved block configurations: channels, spatial sizes, padding and taps.

This is the single place that decides the network's shapes. The cost counters
(:mod:`search_space.cost`) and the PyTorch builder (:mod:`search_space.build`) both
read it, so the Flops a genome is charged are those of the network that is built.
"""

from __future__ import annotations

from dataclasses import dataclass

from search_space.genome import Genome

INPUT_CHANNELS = 3


def same_padding(size: int, kernel_size: int, stride: int) -> tuple[int, int]:
    """TensorFlow "same" padding (before, after) for one spatial axis.

    The output has ``ceil(size / stride)`` elements; the extra element of an odd
    total padding goes after, as TensorFlow does.
    """
    out = -(-size // stride)
    total = max((out - 1) * stride + kernel_size - size, 0)
    return total // 2, total - total // 2


@dataclass(frozen=True, slots=True)
class ResolvedBlock:
    index: int
    in_channels: int
    expand_filters: int
    out_channels: int
    kernel_size: int
    stride: int
    activation: str
    in_size: int
    """Spatial side of the block's input (square)."""
    out_size: int
    padding: tuple[int, int]
    """Depthwise "same" padding (before, after), identical on both axes."""
    residual: bool


@dataclass(frozen=True, slots=True)
class ResolvedNetwork:
    input_size: int
    blocks: tuple[ResolvedBlock, ...]
    low_tap: int
    """Index of the block whose output is the head's low tap."""
    head_filters: int

    @property
    def high(self) -> ResolvedBlock:
        return self.blocks[-1]

    @property
    def low(self) -> ResolvedBlock:
        return self.blocks[self.low_tap]

    @property
    def mask_size(self) -> int:
        """Side of the output logits (the low tap's resolution, about half the input)."""
        return self.low.out_size


def mask_size_for(input_size: int) -> int:
    """Side of a network's logits, and so of its label masks, for an input side: ``ceil(input_size / 2)``.

    Every genome's low tap (the head's output resolution) sits after exactly one stride-2
    block, each of which rounds up; :attr:`ResolvedNetwork.mask_size` of any genome of that
    input size equals this.
    """
    return -(-input_size // 2)


def low_tap_index(genome: Genome) -> int:
    """The last block that still works at 1/2 resolution: the one just before the second stride-2 block."""
    seen = 0
    for i, block in enumerate(genome.blocks):
        if block.stride == 2:
            seen += 1
            if seen == 2:
                return i - 1
    raise ValueError("genome has fewer than two stride-2 blocks")  # Genome validation prevents this


def resolve(genome: Genome) -> ResolvedNetwork:
    blocks: list[ResolvedBlock] = []
    channels = INPUT_CHANNELS
    size = genome.input_size
    for i, b in enumerate(genome.blocks):
        out_size = -(-size // b.stride)
        blocks.append(
            ResolvedBlock(
                index=i,
                in_channels=channels,
                expand_filters=b.expand_filters,
                out_channels=b.filters,
                kernel_size=b.kernel_size,
                stride=b.stride,
                activation=b.activation,
                in_size=size,
                out_size=out_size,
                padding=same_padding(size, b.kernel_size, b.stride),
                residual=b.stride == 1 and channels == b.filters,
            )
        )
        channels = b.filters
        size = out_size
    return ResolvedNetwork(
        input_size=genome.input_size,
        blocks=tuple(blocks),
        low_tap=low_tap_index(genome),
        head_filters=genome.head_filters,
    )
