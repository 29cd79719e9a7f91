"""The analytic counters (CONTRACT §2) and the shape resolution they read.

The torch cross-checks (FlopCounterMode, parameter count, output shape) are in test_build.py.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space.cost import (
    FLOAT32_BYTES,
    activation_schedule,
    count_flops,
    count_params,
    count_peak_ram_bytes,
    genome_cost,
    genome_flops,
)
from search_space.genome import Block, Genome
from search_space.resolve import low_tap_index, mask_size_for, resolve, same_padding
from search_space.space import IntRange, SearchSpace
from testkit.genomes import HAND
from tests.search_space.strategies import genomes


def test_hand_resolution() -> None:
    net = resolve(HAND)
    assert [(b.in_channels, b.out_channels) for b in net.blocks] == [(3, 8), (8, 8), (8, 12)]
    assert [(b.in_size, b.out_size) for b in net.blocks] == [(8, 4), (4, 4), (4, 2)]
    # TF same: total = max((out - 1) * s + k - n, 0), the odd unit after
    #   b0: (4-1)*2 + 3 - 8 = 1;  b1: (4-1)*1 + 2 - 4 = 1;  b2: (2-1)*2 + 3 - 4 = 1
    assert [b.padding for b in net.blocks] == [(0, 1), (0, 1), (0, 1)]
    assert [b.residual for b in net.blocks] == [False, True, False]
    assert net.low_tap == 1 and net.low.out_size == 4 and net.high.out_size == 2
    assert net.mask_size == 4


def test_hand_flops() -> None:
    # MACs per convolution: in_ch * out_ch * out_h * out_w (1x1), ch * k*k * out_h * out_w (depthwise)
    b0 = 3 * 8 * 8 * 8 + 8 * 3 * 3 * 4 * 4 + 8 * 8 * 4 * 4  # 1536 + 1152 + 1024 = 3712
    b1 = 8 * 32 * 4 * 4 + 32 * 2 * 2 * 4 * 4 + 32 * 8 * 4 * 4  # 4096 + 2048 + 4096 = 10240
    b2 = 8 * 8 * 4 * 4 + 8 * 3 * 3 * 2 * 2 + 8 * 12 * 2 * 2  # 1024 + 288 + 384 = 1696
    head = (
        12 * 4 * 2 * 2  # cbr 1x1 on the high tap (12 ch, 2x2) to 4 filters: 192
        + 12 * 4  # gate 1x1 on the 1x1 pooled high features: 48
        + 4 * 3 * 4 * 4  # high classifier after upsampling to the low tap's 4x4: 192
        + 8 * 3 * 4 * 4  # low classifier on the low tap (8 ch, 4x4): 384
    )  # 816
    assert b0 + b1 + b2 + head == 16464
    assert genome_flops(HAND) == genome_cost(HAND).flops == 2 * 16464 == 32928


def test_hand_params() -> None:
    # conv weights (no bias) + BN weight and bias per output channel
    b0 = (3 * 8 + 2 * 8) + (8 * 9 + 2 * 8) + (8 * 8 + 2 * 8)  # 40 + 88 + 80 = 208
    b1 = (8 * 32 + 2 * 32) + (32 * 4 + 2 * 32) + (32 * 8 + 2 * 8)  # 320 + 192 + 272 = 784
    b2 = (8 * 8 + 2 * 8) + (8 * 9 + 2 * 8) + (8 * 12 + 2 * 12)  # 80 + 88 + 120 = 288
    head = (
        (12 * 4 + 2 * 4)  # cbr conv + BN: 56
        + 12 * 4  # gate conv, no bias: 48
        + (4 * 3 + 3)  # high classifier with bias: 15
        + (8 * 3 + 3)  # low classifier with bias: 27
    )  # 146
    assert b0 + b1 + b2 + head == 1426
    cost = genome_cost(HAND)
    assert cost.params == 1426
    assert cost.flash_bytes == 4 * 1426


def test_hand_activation_schedule_and_peak_ram() -> None:
    # elements alive at each step (float32):
    #   input 3*8*8 = 192
    #   b0: expand 8*8*8 = 512, dw 8*4*4 = 128, out 8*4*4 = 128
    #   b1 (shortcut keeps its input, 128): expand 32*16 = 512, dw 32*16 = 512, out 128; its output is the low tap
    #   b2 (the low tap stays alive): expand 8*16 = 128, dw 8*2*2 = 32, out 12*2*2 = 48
    #   head: cbr 4*2*2 = 16, pooled 12, gate 4, up 4*4*4 = 64, logits 3*4*4 = 48
    expected = [
        192 + 512,  # b0 expand: input + expanded
        512 + 128,  # b0 depthwise
        128 + 128,  # b0 project
        128 + 512,  # b1 expand
        128 + 512 + 512,  # b1 depthwise, with the shortcut: the peak
        128 + 512 + 128,  # b1 project, with the shortcut
        128 + 128,  # b2 expand: its input *is* the low tap, counted once
        128 + 128 + 32,  # b2 depthwise + low
        128 + 32 + 48,  # b2 project + low
        128 + 48 + 16,  # cbr: low + high + cbr
        128 + 48 + 16 + 12,  # pooling the high features
        128 + 16 + 12 + 4,  # gate 1x1 (high is freed)
        128 + 16 + 64,  # upsampling
        128 + 64 + 48,  # high classifier
        128 + 48 + 48,  # low classifier
    ]
    schedule = activation_schedule(resolve(HAND))
    assert [sum(step.values()) for step in schedule] == expected
    assert max(expected) == 1152
    assert count_peak_ram_bytes(resolve(HAND)) == genome_cost(HAND).peak_ram_bytes == 4 * 1152


def test_mask_size_of_the_hand_genome() -> None:
    assert genome_cost(HAND).mask_size == 4


@pytest.mark.parametrize(
    ("size", "kernel", "stride", "expected"),
    [
        (5, 3, 1, (1, 1)),
        (5, 2, 1, (0, 1)),  # even kernel: the odd unit goes after
        (5, 4, 1, (1, 2)),
        (6, 6, 1, (2, 3)),
        (5, 1, 1, (0, 0)),
        (5, 3, 2, (1, 1)),  # odd size, out = 3
        (6, 3, 2, (0, 1)),
        (6, 2, 2, (0, 0)),
        (7, 2, 2, (0, 1)),
        (7, 4, 2, (1, 2)),
        (33, 6, 2, (2, 3)),
        (32, 12, 2, (5, 5)),
        (4, 1, 2, (0, 0)),  # negative total clamps to 0
        (1, 12, 1, (5, 6)),  # kernel larger than the input
        (1, 3, 2, (1, 1)),
        (2, 12, 2, (5, 5)),
    ],
)
def test_same_padding_known_values(size: int, kernel: int, stride: int, expected: tuple[int, int]) -> None:
    assert same_padding(size, kernel, stride) == expected


@settings(max_examples=500, deadline=None)
@given(st.integers(1, 80), st.integers(1, 16), st.sampled_from([1, 2]))
def test_same_padding_matches_the_tensorflow_formula(size: int, kernel: int, stride: int) -> None:
    # TensorFlow's documented form: pad_along = max(k - s, 0) if n % s == 0 else max(k - n % s, 0)
    total = max(kernel - stride, 0) if size % stride == 0 else max(kernel - size % stride, 0)
    before, after = same_padding(size, kernel, stride)
    assert (before, after) == (total // 2, total - total // 2)
    # and the padded valid convolution has ceil(n / s) outputs
    assert (size + before + after - kernel) // stride + 1 == math.ceil(size / stride)


@pytest.mark.parametrize(
    ("strides", "tap"),
    [((2, 2), 0), ((1, 2, 1, 2, 2), 2), ((2, 1, 1, 2), 2), ((1, 1, 2, 2, 1, 2), 2), ((2, 2, 2, 2), 0)],
)
def test_low_tap_is_the_block_before_the_second_stride2_block(strides: tuple[int, ...], tap: int) -> None:
    g = Genome(
        input_size=40,
        head_filters=8,
        blocks=tuple(Block(16, 3, s, "relu6", 16) for s in strides),
    )
    assert low_tap_index(g) == tap == resolve(g).low_tap
    # the low tap works at 1/2 of the input resolution
    assert resolve(g).low.out_size == 20


def test_residual_rule() -> None:
    g = Genome(
        input_size=40,
        head_filters=8,
        blocks=(
            Block(16, 3, 1, "relu6", 3),  # stride 1, 3 -> 3 channels: shortcut from the RGB input
            Block(16, 3, 2, "relu6", 16),  # stride 2: never
            Block(16, 3, 1, "relu6", 16),  # stride 1, 16 -> 16: shortcut
            Block(16, 3, 1, "relu6", 24),  # stride 1, 16 -> 24: none
            Block(16, 3, 2, "relu6", 24),  # stride 2, 24 -> 24: never
        ),
    )
    assert [b.residual for b in resolve(g).blocks] == [True, False, True, False, False]


@settings(max_examples=300, deadline=None)
@given(genomes(SearchSpace(even_input_size=False, input_size=IntRange(1, 99, 1))))
def test_mask_size_is_half_the_input_rounded_up(g: Genome) -> None:
    expected = math.ceil(g.input_size / 2)
    assert genome_cost(g).mask_size == expected == resolve(g).mask_size == mask_size_for(g.input_size)


@settings(max_examples=300, deadline=None)
@given(genomes())
def test_cost_fields_agree(g: Genome) -> None:
    cost = genome_cost(g)
    net = resolve(g)
    assert cost.flops == genome_flops(g) == count_flops(net)
    assert cost.params == count_params(net)
    assert cost.flash_bytes == FLOAT32_BYTES * cost.params
    assert cost.peak_ram_bytes == FLOAT32_BYTES * max(sum(s.values()) for s in activation_schedule(net))
    # the peak holds at least the input together with the first expansion
    b0 = net.blocks[0]
    assert cost.peak_ram_bytes >= 4 * (3 * g.input_size**2 + b0.expand_filters * g.input_size**2)
    assert cost.flops > 0 and cost.flops % 2 == 0
    assert genome_cost(g) == cost  # pure


def test_flops_grow_with_every_width_and_the_input() -> None:
    base = HAND
    wider = [
        base.replace(input_size=10),
        base.replace(head_filters=5),
        base.replace(blocks=(base.blocks[0], Block(40, 2, 1, "hard_swish", 8), base.blocks[2])),
        base.replace(blocks=(base.blocks[0], Block(32, 3, 1, "hard_swish", 8), base.blocks[2])),
        base.replace(blocks=(*base.blocks[:2], Block(8, 3, 2, "relu6", 16))),
    ]
    for g in wider:
        assert genome_flops(g) > genome_flops(base)
    # activation changes cost nothing in flops or params
    relu = base.replace(blocks=(base.blocks[0], Block(32, 2, 1, "relu6", 8), base.blocks[2]))
    assert genome_cost(relu) == genome_cost(base)


@settings(max_examples=300, deadline=None)
@given(genomes(SearchSpace(even_input_size=False, input_size=IntRange(1, 80), num_blocks=IntRange(2, 8))))
def test_peak_ram_arithmetic_equals_the_schedule(g: Genome) -> None:
    # count_peak_ram_bytes walks the schedule in plain arithmetic; both must agree everywhere
    net = resolve(g)
    assert count_peak_ram_bytes(net) == FLOAT32_BYTES * max(sum(s.values()) for s in activation_schedule(net))
