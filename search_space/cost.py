"""Analytic, torch-free cost counters of a genome (CONTRACT §2).

- ``flops``: 2 x multiply-accumulates of every convolution (depthwise and head 1x1s
  included) at batch 1; BN, activations, pooling, upsampling, bias and elementwise
  ops are free. This equals ``torch.utils.flop_counter.FlopCounterMode`` on the built
  network.
- ``params``: trainable parameters of the built PyTorch model (conv weights, BN
  affine weights and biases, the two classifier biases).
- ``flash_bytes``: 4 x params (float32 weights).
- ``peak_ram_bytes``: the largest sum of float32 activation tensors alive at once
  during inference, simulated layer by layer (see :func:`activation_schedule`).
"""

from __future__ import annotations

from dataclasses import dataclass

from search_space.classes import NUM_CLASSES
from search_space.genome import Genome
from search_space.resolve import INPUT_CHANNELS, ResolvedNetwork, resolve

FLOAT32_BYTES = 4


@dataclass(frozen=True, slots=True)
class Cost:
    flops: int
    params: int
    flash_bytes: int
    peak_ram_bytes: int
    mask_size: int


def count_flops(net: ResolvedNetwork) -> int:
    macs = 0
    for b in net.blocks:
        macs += b.in_channels * b.expand_filters * b.in_size**2  # 1x1 expand
        macs += b.expand_filters * b.kernel_size**2 * b.out_size**2  # depthwise
        macs += b.expand_filters * b.out_channels * b.out_size**2  # 1x1 project
    high, low, hf = net.high, net.low, net.head_filters
    macs += high.out_channels * hf * high.out_size**2  # cbr 1x1
    macs += high.out_channels * hf  # gate 1x1 on the pooled 1x1 features
    macs += hf * NUM_CLASSES * low.out_size**2  # high classifier, after upsampling
    macs += low.out_channels * NUM_CLASSES * low.out_size**2  # low classifier
    return 2 * macs


def count_params(net: ResolvedNetwork) -> int:
    params = 0
    for b in net.blocks:
        e, f = b.expand_filters, b.out_channels
        params += b.in_channels * e + 2 * e  # expand conv + BN
        params += e * b.kernel_size**2 + 2 * e  # depthwise conv + BN
        params += e * f + 2 * f  # project conv + BN
    hf = net.head_filters
    params += net.high.out_channels * hf + 2 * hf  # cbr conv + BN
    params += net.high.out_channels * hf  # gate conv (no bias)
    params += hf * NUM_CLASSES + NUM_CLASSES  # high classifier with bias
    params += net.low.out_channels * NUM_CLASSES + NUM_CLASSES  # low classifier with bias
    return params


def activation_schedule(net: ResolvedNetwork) -> list[dict[str, int]]:
    """The float32 tensors alive (name → elements) at each step of inference.

    A step is one convolution (or pooling / upsampling) with its input and output,
    plus what is kept for later: the block input while a residual block runs, and the
    low tap from the moment it is produced until the low classifier has read it. BN
    and activations run in place; residual and head additions write into one operand.
    """
    steps: list[dict[str, int]] = []
    low_elems = net.low.out_channels * net.low.out_size**2
    kept_low: dict[str, int] = {}
    x_name, x_elems = "input", INPUT_CHANNELS * net.input_size**2
    for b in net.blocks:
        expanded = b.expand_filters * b.in_size**2
        dw = b.expand_filters * b.out_size**2
        out = b.out_channels * b.out_size**2
        name = f"b{b.index}"
        steps.append({**kept_low, x_name: x_elems, f"{name}.expand": expanded})
        shortcut = {x_name: x_elems} if b.residual else {}
        steps.append({**kept_low, **shortcut, f"{name}.expand": expanded, f"{name}.dw": dw})
        steps.append({**kept_low, **shortcut, f"{name}.dw": dw, name: out})
        if b.index == net.low_tap:
            kept_low = {"low": out}
            x_name = "low"
        else:
            x_name = name
        x_elems = out
    hf = net.head_filters
    high = {x_name: x_elems}
    cbr = hf * net.high.out_size**2
    pooled = net.high.out_channels
    up = hf * net.low.out_size**2
    logits = NUM_CLASSES * net.low.out_size**2
    steps.append({**kept_low, **high, "cbr": cbr})
    steps.append({**kept_low, **high, "cbr": cbr, "pooled": pooled})
    steps.append({**kept_low, "cbr": cbr, "pooled": pooled, "gate": hf})
    steps.append({**kept_low, "cbr": cbr, "up": up})
    steps.append({**kept_low, "up": up, "high_logits": logits})
    steps.append({"low": low_elems, "high_logits": logits, "low_logits": logits})
    return steps


def count_peak_ram_bytes(net: ResolvedNetwork) -> int:
    """``FLOAT32_BYTES`` x the largest step of :func:`activation_schedule`, without building it.

    The same walk in plain arithmetic (the schedule's dicts cost most of the counting time):
    ``kept`` is the low tap once produced; the input of the block right after the low tap *is*
    the low tap, so it is counted once.
    """
    peak = 0
    kept = 0
    x = INPUT_CHANNELS * net.input_size**2
    x_is_low = False
    for b in net.blocks:
        expanded = b.expand_filters * b.in_size**2
        dw = b.expand_filters * b.out_size**2
        out = b.out_channels * b.out_size**2
        shortcut = x if b.residual and not x_is_low else 0
        peak = max(
            peak,
            (0 if x_is_low else kept) + x + expanded,
            kept + shortcut + expanded + dw,
            kept + shortcut + dw + out,
        )
        if b.index == net.low_tap:
            kept, x_is_low = out, True
        else:
            x_is_low = False
        x = out
    hf = net.head_filters
    cbr = hf * net.high.out_size**2
    pooled = net.high.out_channels
    up = hf * net.low.out_size**2
    logits = NUM_CLASSES * net.low.out_size**2
    peak = max(
        peak,
        kept + x + cbr + pooled,  # pooling the high features, the cbr output alive (covers the cbr step)
        kept + cbr + pooled + hf,
        kept + cbr + up,
        kept + up + logits,
        kept + 2 * logits,
    )
    return FLOAT32_BYTES * peak


def genome_cost(genome: Genome) -> Cost:
    net = resolve(genome)
    params = count_params(net)
    return Cost(
        flops=count_flops(net),
        params=params,
        flash_bytes=FLOAT32_BYTES * params,
        peak_ram_bytes=count_peak_ram_bytes(net),
        mask_size=net.mask_size,
    )


def genome_flops(genome: Genome) -> int:
    return count_flops(resolve(genome))
