"""The search space: genomes, mutation, cost counters and device profiles (pure, torch-free).

The PyTorch builder lives in :mod:`search_space.build` and is imported explicitly.
"""

from search_space.cost import Cost, genome_cost, genome_flops
from search_space.devices import (
    BASE_FLOPS,
    DEFAULT_DEVICE,
    DEVICES,
    PAPER_MULTIPLIERS,
    STM32F746G_DISCO,
    DeviceProfile,
    fit_profile,
    flops_threshold,
    get_device,
)
from search_space.genome import Block, Genome, GenomeError
from search_space.mutation import ChildGenerationError, Offspring, mutate, spawn_children
from search_space.space import DEFAULT_SPACE, SearchSpace, in_search_space, minimal_parent, random_genome

__all__ = [
    "BASE_FLOPS",
    "DEFAULT_DEVICE",
    "DEFAULT_SPACE",
    "DEVICES",
    "PAPER_MULTIPLIERS",
    "STM32F746G_DISCO",
    "Block",
    "ChildGenerationError",
    "Cost",
    "DeviceProfile",
    "Genome",
    "GenomeError",
    "Offspring",
    "SearchSpace",
    "fit_profile",
    "flops_threshold",
    "genome_cost",
    "genome_flops",
    "get_device",
    "in_search_space",
    "minimal_parent",
    "mutate",
    "random_genome",
    "spawn_children",
]
