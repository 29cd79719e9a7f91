"""Networks of the search space with weights far from a fresh initialisation, for export checks.

Random conv weights, random BN affine parameters and BN statistics taken from random inputs,
so that BN is far from the identity and a wrong fold or layout shows (tests/worker/test_tflite.py,
benchmarks/bench_tflm.py).
"""

from __future__ import annotations

import torch

from search_space.build import build_model
from search_space.genome import Genome


def randomized_model(genome: Genome, seed: int = 0) -> torch.nn.Module:
    """``genome``'s network, randomized from ``seed``, in eval mode."""
    model = build_model(genome)
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    for module in model.modules():
        if isinstance(module, torch.nn.Conv2d):
            module.reset_parameters()
        if isinstance(module, torch.nn.BatchNorm2d):
            with torch.no_grad():
                module.weight.uniform_(0.5, 1.5, generator=gen)
                module.bias.uniform_(-0.5, 0.5, generator=gen)
            module.momentum = None  # cumulative average: the running stats become these batch stats
            module.reset_running_stats()
    model.train()
    with torch.no_grad():
        model(torch.rand(8, 3, genome.input_size, genome.input_size, generator=gen) * 2 - 1)
    return model.eval()
