"""Genome → ``torch.nn.Module`` (CONTRACT §1). Imports torch; the counters do not."""

from __future__ import annotations

import torch
from torch import nn

from search_space.genome import Genome
from search_space.modules import InvertedResidual, LRASPPHead
from search_space.resolve import ResolvedNetwork, resolve


class AffordanceNet(nn.Module):
    """Single-branch MobileNetV2-style backbone with an LR-ASPP head; 3-class logits at the low tap's size."""

    def __init__(self, net: ResolvedNetwork) -> None:
        super().__init__()
        self.input_size = net.input_size
        self.mask_size = net.mask_size
        self.low_tap = net.low_tap
        self.blocks = nn.ModuleList(InvertedResidual(cfg) for cfg in net.blocks)
        self.head = LRASPPHead(net.low.out_channels, net.high.out_channels, net.head_filters)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        low = x
        for i, block in enumerate(self.blocks):
            x = block(x)
            if i == self.low_tap:
                low = x
        return self.head(low, x)


def build_model(genome: Genome, channels_last: bool = True) -> AffordanceNet:
    model = AffordanceNet(resolve(genome))
    if channels_last:
        # nn.Module.to accepts memory_format at run time; its type stubs do not list it.
        model = model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    return model
