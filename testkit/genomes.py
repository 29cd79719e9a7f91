"""Genomes the tests name: the contract's example (CONTRACT §1) and a small one counted by hand."""

from __future__ import annotations

import copy
from typing import Any

from search_space.genome import Block, Genome

CONTRACT_GENOME: dict[str, Any] = {
    "input_size": 46,
    "head_filters": 10,
    "blocks": [
        {"expand_filters": 10, "kernel_size": 2, "stride": 2, "activation": "hard_swish", "filters": 20},
        {"expand_filters": 34, "kernel_size": 4, "stride": 1, "activation": "hard_swish", "filters": 24},
        {"expand_filters": 26, "kernel_size": 6, "stride": 2, "activation": "relu6", "filters": 40},
    ],
}
"""The example genome of CONTRACT §1, as clients send it."""


def contract_genome() -> dict[str, Any]:
    """A fresh copy of :data:`CONTRACT_GENOME` to change."""
    return copy.deepcopy(CONTRACT_GENOME)


# A small genome to count by hand: 8x8 input, three blocks, head of 4 filters.
#   block 0: 3 -> e8 -> 8,  k3 s2, 8x8 -> 4x4
#   block 1: 8 -> e32 -> 8, k2 s1, 4x4 -> 4x4, identity shortcut (stride 1, 8 == 8); the low tap
#   block 2: 8 -> e8 -> 12, k3 s2, 4x4 -> 2x2 (the second stride-2 block)
HAND = Genome(
    input_size=8,
    head_filters=4,
    blocks=(
        Block(expand_filters=8, kernel_size=3, stride=2, activation="relu6", filters=8),
        Block(expand_filters=32, kernel_size=2, stride=1, activation="hard_swish", filters=8),
        Block(expand_filters=8, kernel_size=3, stride=2, activation="relu6", filters=12),
    ),
)
