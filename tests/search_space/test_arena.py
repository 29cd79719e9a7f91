"""The torch-free predictor of TensorFlow Lite Micro's arena (search_space.arena).

The golden figures were measured in the TFLM host interpreter (tflite-micro 0.dev20261023182759)
on networks exported by worker/tflite with random weights and BN statistics; the head (the
planned activations) is predicted exactly, the persistent tail by a fitted model.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings

from search_space.arena import (
    ARENA_ALIGNMENT,
    ArenaBuffer,
    ArenaPrecision,
    arena_buffers,
    greedy_plan,
    predicted_arena_bytes,
    predicted_arena_head_bytes,
    predicted_arena_tail_bytes,
    tflite_ops,
)
from search_space.cost import genome_cost
from search_space.genome import Genome
from search_space.resolve import resolve
from testkit.genomes import CONTRACT_GENOME, HAND
from tests.search_space.strategies import genomes

# canonical → (fp32 head, fp32 tail, int8 head, int8 tail), bytes, as TFLM allocated them
MEASURED: dict[str, tuple[int, int, int, int]] = {
    HAND.canonical(): (4608, 6064, 1152, 6128),
    Genome.from_dict(CONTRACT_GENOME).canonical(): (169280, 7168, 42336, 7232),
    "i32_h8/e16_k3_s2_r6_f16/e32_k3_s1_hs_f16/e32_k3_s2_r6_f24": (98304, 6864, 24576, 6928),
    "i33_h8/e16_k4_s2_hs_f16/e32_k3_s1_hs_f16/e32_k2_s2_r6_f24": (139392, 7104, 34848, 7168),
    "i60_h29/e126_k6_s2_hs_f48/e199_k9_s2_hs_f32": (3628800, 10768, 907200, 10832),
    "i36_h31/e102_k8_s2_hs_f26/e247_k12_s2_r6_f13": (1057536, 10624, 264384, 10688),
    "i36_h30/e92_k12_s2_hs_f49/e170_k5_s1_r6_f45/e247_k11_s1_hs_f35/e162_k10_s2_r6_f30/e148_k8_s1_hs_f50"
    "/e25_k6_s1_hs_f19/e32_k4_s1_r6_f62/e117_k2_s2_r6_f48": (953856, 28624, 238464, 28688),
    # the high features are 1x1 here: the converter drops the MEAN
    "i64_h29/e178_k4_s2_hs_f13/e120_k12_s1_r6_f41/e223_k8_s2_hs_f54/e15_k9_s1_hs_f53/e225_k11_s2_r6_f18"
    "/e136_k5_s1_r6_f42/e243_k10_s2_r6_f33/e139_k7_s2_hs_f25/e176_k10_s2_r6_f32": (5832704, 0, 0, 0),
}
TAIL_TOLERANCE = 0.05


@pytest.mark.parametrize("canonical", list(MEASURED))
def test_the_head_is_tflms_plan_exactly(canonical: str) -> None:
    net = resolve(Genome.from_canonical(canonical))
    fp32_head, _, int8_head, _ = MEASURED[canonical]
    assert predicted_arena_head_bytes(net, "fp32") == fp32_head
    if int8_head:
        assert predicted_arena_head_bytes(net, "int8") == int8_head


@pytest.mark.parametrize("canonical", [c for c, m in MEASURED.items() if m[1]])
def test_the_tail_is_close_to_tflms(canonical: str) -> None:
    genome = Genome.from_canonical(canonical)
    fp32_head, fp32_tail, int8_head, int8_tail = MEASURED[canonical]
    cases: list[tuple[ArenaPrecision, int, int]] = [("fp32", fp32_head, fp32_tail), ("int8", int8_head, int8_tail)]
    for precision, head, tail in cases:
        predicted = predicted_arena_tail_bytes(resolve(genome), precision)
        assert abs(predicted - tail) <= TAIL_TOLERANCE * tail, (precision, predicted, tail)
        total = predicted_arena_bytes(genome, precision)
        assert abs(total - (head + tail)) <= 0.02 * (head + tail)  # the tiny HAND: 1.1%, the tail being most of it


def test_hand_genome_ops_and_plan() -> None:
    net = resolve(HAND)
    ops = tflite_ops(net)
    assert [op.kind for op in ops] == [
        "CONV_2D", "DEPTHWISE_CONV_2D", "CONV_2D",  # block 0, relu6 fused
        "CONV_2D", "HARD_SWISH", "DEPTHWISE_CONV_2D", "HARD_SWISH", "CONV_2D", "ADD",  # block 1, shortcut
        "CONV_2D", "DEPTHWISE_CONV_2D", "CONV_2D",  # block 2
        "CONV_2D", "MEAN", "CONV_2D", "LOGISTIC", "MUL", "RESIZE_BILINEAR", "CONV_2D", "CONV_2D", "ADD",  # head
    ]
    assert ops[-2].inputs == ("b1.add",)  # the low classifier reads the low tap, last
    # The largest set alive together: at block 1's first HARD_SWISH, its input and output (32 x 4 x 4 each)
    # and the block's input (8 x 4 x 4), kept for the shortcut; 4 bytes each.
    assert predicted_arena_head_bytes(net, "fp32") == (2 * 32 * 16 + 8 * 16) * 4 == 4608
    assert predicted_arena_head_bytes(net, "fp32") >= genome_cost(HAND).peak_ram_bytes


def test_the_mean_is_dropped_for_1x1_high_features() -> None:
    genome = Genome.from_canonical(next(c for c in MEASURED if c.startswith("i64_h29")))
    assert resolve(genome).high.out_size == 1
    kinds = [op.kind for op in tflite_ops(resolve(genome))]
    assert "MEAN" not in kinds and kinds[-8:-6] == ["CONV_2D", "CONV_2D"]  # cbr, then the gate on the 1x1 features


def test_greedy_plan_places_largest_first_in_the_first_gap() -> None:
    buffers = [
        ArenaBuffer("a", 64, 0, 1),
        ArenaBuffer("b", 32, 1, 2),
        ArenaBuffer("c", 64, 2, 3),  # not alive with a: shares its offset
        ArenaBuffer("d", 16, 0, 3),
    ]
    offsets = greedy_plan(buffers)
    # size order: c (last added of the two 64s goes first, as TFLM's sort does), a, b, d
    assert offsets == {"c": 0, "a": 0, "b": 64, "d": 96}


def test_buffer_sizes_are_aligned() -> None:
    for precision in ("fp32", "int8"):
        assert all(b.size % ARENA_ALIGNMENT == 0 for b in arena_buffers(resolve(HAND), precision))


def test_genome_and_resolved_network_give_the_same_figure() -> None:
    assert predicted_arena_bytes(HAND, "int8") == predicted_arena_bytes(resolve(HAND), "int8")


@settings(max_examples=60, deadline=None)
@given(genomes())
def test_plan_is_valid_and_bounded(genome: Genome) -> None:
    net = resolve(genome)
    for precision in ("fp32", "int8"):
        buffers = arena_buffers(net, precision)
        offsets = greedy_plan(buffers)
        for i, a in enumerate(buffers):
            for b in buffers[i + 1:]:
                if a.first <= b.last and b.first <= a.last:  # alive at a common op: must not overlap
                    assert offsets[a.name] + a.size <= offsets[b.name] or offsets[b.name] + b.size <= offsets[a.name]
        head = predicted_arena_head_bytes(net, precision)
        live = max(sum(b.size for b in buffers if b.first <= t <= b.last) for t in range(len(tflite_ops(net))))
        assert live <= head <= sum(b.size for b in buffers)
    # Every step of the contract's schedule is a set of tensors TFLite holds at once (unaligned, in place).
    assert predicted_arena_head_bytes(net, "fp32") >= genome_cost(genome).peak_ram_bytes
    assert predicted_arena_tail_bytes(net, "int8") == predicted_arena_tail_bytes(net, "fp32") + 64
