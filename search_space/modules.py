"""PyTorch building blocks: the inverted residual block and the LR-ASPP head.

Only :mod:`search_space.build` and the worker import this module; counting Flops
never needs torch.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from search_space.classes import NUM_CLASSES
from search_space.resolve import ResolvedBlock


def activation_module(name: str) -> nn.Module:
    if name == "relu6":
        return nn.ReLU6(inplace=True)
    if name == "hard_swish":
        return nn.Hardswish(inplace=True)
    raise ValueError(f"activation: unknown activation {name!r}")


class InvertedResidual(nn.Module):
    """1x1 expand + BN + act, depthwise kxk ("same" padding) + BN + act, 1x1 project + BN."""

    def __init__(self, cfg: ResolvedBlock) -> None:
        super().__init__()
        e = cfg.expand_filters
        self.residual = cfg.residual
        self.expand = nn.Sequential(
            nn.Conv2d(cfg.in_channels, e, 1, bias=False), nn.BatchNorm2d(e), activation_module(cfg.activation)
        )
        before, after = cfg.padding
        self.pad = nn.ZeroPad2d((before, after, before, after)) if before or after else nn.Identity()
        self.depthwise = nn.Sequential(
            nn.Conv2d(e, e, cfg.kernel_size, stride=cfg.stride, groups=e, bias=False),
            nn.BatchNorm2d(e),
            activation_module(cfg.activation),
        )
        self.project = nn.Sequential(nn.Conv2d(e, cfg.out_channels, 1, bias=False), nn.BatchNorm2d(cfg.out_channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.project(self.depthwise(self.pad(self.expand(x))))
        return x + y if self.residual else y


class LRASPPHead(nn.Module):
    """LR-ASPP: a gated 1x1 branch on the high features, upsampled and summed with a low-tap classifier."""

    def __init__(self, low_channels: int, high_channels: int, head_filters: int) -> None:
        super().__init__()
        self.cbr = nn.Sequential(
            nn.Conv2d(high_channels, head_filters, 1, bias=False), nn.BatchNorm2d(head_filters), nn.ReLU(inplace=True)
        )
        self.scale = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Conv2d(high_channels, head_filters, 1, bias=False), nn.Sigmoid()
        )
        self.low_classifier = nn.Conv2d(low_channels, NUM_CLASSES, 1)
        self.high_classifier = nn.Conv2d(head_filters, NUM_CLASSES, 1)

    def forward(self, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
        x = self.cbr(high) * self.scale(high)
        x = F.interpolate(x, size=low.shape[-2:], mode="bilinear", align_corners=False)
        return self.low_classifier(low) + self.high_classifier(x)
