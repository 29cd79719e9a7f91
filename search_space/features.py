"""A genome as a fixed-length vector of named numbers, for the performance predictor (pure, plain floats).

:func:`genome_features` describes a network by its shape (:func:`search_space.resolve.resolve`)
and its counted costs (:func:`search_space.cost.genome_cost`), one float per name of
:data:`FEATURE_NAMES`, in that order, whatever the number of blocks. The costs enter as
``log10`` (they span four orders of magnitude over the space); ``flash_bytes`` is left out,
being ``4 x params`` exactly. The predictor (:mod:`core.predictor`) fits on these vectors.
"""

from __future__ import annotations

import math

from search_space.cost import Cost, genome_cost
from search_space.genome import Genome
from search_space.resolve import resolve

FEATURE_NAMES: tuple[str, ...] = (
    "input_size_px",
    "head_filters",
    "blocks",
    "stride2_blocks",
    "residual_blocks",
    "blocks_at_half_resolution",
    "hard_swish_share",
    "mean_kernel_size",
    "max_kernel_size",
    "mean_filters",
    "max_filters",
    "low_tap_filters",
    "high_filters",
    "mean_expand_filters",
    "max_expand_filters",
    "mean_expansion_ratio",
    "mask_size_px",
    "high_size_px",
    "log10_flops",
    "log10_params",
    "log10_peak_ram_bytes",
)
"""The name of each feature, in the order of :func:`genome_features`' vector."""


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def genome_features(genome: Genome, cost: Cost | None = None) -> tuple[float, ...]:
    """``genome``'s features, as :data:`FEATURE_NAMES` names them (``cost``: its :func:`genome_cost`, if counted)."""
    counted = cost if cost is not None else genome_cost(genome)
    net = resolve(genome)
    blocks = net.blocks
    kernels = [float(b.kernel_size) for b in blocks]
    filters = [float(b.out_channels) for b in blocks]
    expands = [float(b.expand_filters) for b in blocks]
    values = (
        float(genome.input_size),
        float(genome.head_filters),
        float(len(blocks)),
        float(sum(b.stride == 2 for b in blocks)),
        float(sum(b.residual for b in blocks)),
        float(net.low_tap + 1),
        sum(b.activation == "hard_swish" for b in blocks) / len(blocks),
        _mean(kernels),
        max(kernels),
        _mean(filters),
        max(filters),
        float(net.low.out_channels),
        float(net.high.out_channels),
        _mean(expands),
        max(expands),
        _mean([b.expand_filters / b.in_channels for b in blocks]),
        float(net.mask_size),
        float(net.high.out_size),
        math.log10(max(counted.flops, 1)),
        math.log10(max(counted.params, 1)),
        math.log10(max(counted.peak_ram_bytes, 1)),
    )
    return values


def named_features(genome: Genome, cost: Cost | None = None) -> dict[str, float]:
    """:func:`genome_features` keyed by :data:`FEATURE_NAMES` (for reading, not fitting)."""
    return dict(zip(FEATURE_NAMES, genome_features(genome, cost), strict=True))
