"""The torch-free predictor of TensorFlow Lite Micro's arena (search_space.arena).

The golden figures were measured in the TFLM host interpreter (tflite-micro 0.dev20261023182759)
on networks exported by worker/tflite with random weights and BN statistics; the head (the
planned activations) is predicted exactly, the persistent tail by a fitted model, checked on
genomes outside its fit too (:data:`HELD_OUT`).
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

HELD_OUT: dict[str, tuple[int, int, int, int]] = {
    "i54_h17/e15_k9_s1_r6_f18/e36_k7_s2_r6_f32/e147_k3_s1_r6_f54/e63_k8_s2_r6_f63"
    "/e204_k8_s1_r6_f16/e166_k11_s2_hs_f16/e41_k2_s1_r6_f57/e63_k4_s1_hs_f28/e254_k5_s2_r6_f19"
    "/e248_k5_s2_hs_f9": (857312, 33344, 214336, 33408),
    "i42_h23/e24_k7_s2_r6_f46/e181_k7_s2_r6_f27/e98_k6_s2_hs_f52/e88_k4_s2_hs_f53"
    "/e53_k2_s2_r6_f55/e99_k8_s1_hs_f31/e104_k11_s1_hs_f10": (488064, 21648, 122016, 21712),
    "i42_h27/e70_k9_s2_hs_f41/e72_k9_s2_r6_f45/e199_k7_s2_r6_f35/e250_k3_s1_hs_f40"
    "/e164_k7_s1_hs_f25/e244_k10_s1_hs_f51/e89_k6_s2_r6_f59/e28_k12_s1_hs_f38": (987840, 30688, 246976, 30752),
    "i44_h8/e16_k5_s2_hs_f60/e72_k9_s2_hs_f17/e22_k12_s1_hs_f29": (394944, 8144, 98736, 8208),
    "i42_h22/e35_k4_s2_hs_f17/e23_k8_s2_r6_f37/e244_k11_s1_hs_f39/e184_k7_s2_hs_f26"
    "/e128_k8_s2_r6_f15/e104_k10_s1_hs_f63/e94_k4_s1_hs_f25/e139_k10_s2_r6_f58/e211_k7_s1_hs_f31"
    "/e151_k12_s2_hs_f24/e205_k6_s2_r6_f45/e226_k2_s2_hs_f28/e179_k6_s2_hs_f60/e136_k12_s2_hs_f30"
    "/e78_k12_s2_hs_f30/e244_k4_s2_hs_f29/e140_k4_s1_r6_f61/e100_k9_s2_r6_f54/e179_k8_s1_hs_f27"
    "/e167_k10_s2_r6_f20": (493920, 74144, 123488, 74208),
    "i46_h19/e202_k12_s1_r6_f38/e65_k4_s1_r6_f15/e89_k4_s2_r6_f43/e17_k8_s2_hs_f30"
    "/e105_k12_s1_r6_f23/e191_k7_s2_r6_f30/e111_k6_s2_r6_f52/e220_k10_s2_r6_f43/e165_k6_s1_hs_f42"
    "/e139_k7_s2_hs_f60/e41_k8_s2_hs_f37/e44_k4_s2_hs_f20/e255_k4_s1_hs_f60/e236_k12_s1_hs_f14"
    "/e91_k11_s1_hs_f48/e232_k11_s2_hs_f35": (3419456, 56944, 854880, 57008),
    "i54_h15/e106_k4_s2_hs_f39/e72_k8_s1_hs_f27/e133_k6_s1_hs_f9/e39_k12_s2_r6_f26"
    "/e18_k4_s2_r6_f38/e144_k10_s2_r6_f38/e208_k2_s2_r6_f39/e76_k4_s2_hs_f26/e134_k11_s2_r6_f9"
    "/e202_k4_s2_hs_f42/e189_k7_s2_r6_f37": (2472768, 35936, 618208, 36000),
    "i50_h8/e8_k6_s2_r6_f64/e183_k10_s2_r6_f8/e117_k8_s2_hs_f38/e108_k12_s1_hs_f37"
    "/e220_k3_s2_hs_f61/e8_k8_s2_hs_f27/e44_k4_s2_hs_f29/e145_k4_s2_r6_f12/e195_k5_s2_r6_f58"
    "/e24_k12_s1_hs_f54/e117_k3_s2_hs_f11/e39_k3_s1_r6_f53/e237_k4_s2_hs_f17/e54_k11_s1_hs_f59"
    "/e49_k3_s1_r6_f43/e35_k12_s2_r6_f25/e22_k11_s1_hs_f64/e167_k4_s1_hs_f13/e88_k12_s2_hs_f30"
    "/e248_k12_s2_r6_f16": (741216, 60016, 185312, 60080),
}
"""Genomes the tail's fit (search_space.arena.TAIL_FIT) never saw, measured the same way:
``benchmarks/bench_tflm.py --genomes 8 --seed 5`` (the fit used seeds 0 and 1 and :data:`MEASURED`)."""


@pytest.mark.parametrize("canonical", list(MEASURED))
def test_the_head_is_tflms_plan_exactly(canonical: str) -> None:
    net = resolve(Genome.from_canonical(canonical))
    fp32_head, _, int8_head, _ = MEASURED[canonical]
    assert predicted_arena_head_bytes(net, "fp32") == fp32_head
    if int8_head:
        assert predicted_arena_head_bytes(net, "int8") == int8_head


@pytest.mark.parametrize("canonical", [c for c, m in MEASURED.items() if m[1]])
def test_the_tail_is_close_to_tflms(canonical: str) -> None:
    """In sample: these genomes are among those the tail was fitted on (out of sample: :data:`HELD_OUT`)."""
    genome = Genome.from_canonical(canonical)
    fp32_head, fp32_tail, int8_head, int8_tail = MEASURED[canonical]
    cases: list[tuple[ArenaPrecision, int, int]] = [("fp32", fp32_head, fp32_tail), ("int8", int8_head, int8_tail)]
    for precision, head, tail in cases:
        predicted = predicted_arena_tail_bytes(resolve(genome), precision)
        assert abs(predicted - tail) <= TAIL_TOLERANCE * tail, (precision, predicted, tail)
        total = predicted_arena_bytes(genome, precision)
        assert abs(total - (head + tail)) <= 0.02 * (head + tail)  # the tiny HAND: 1.1%, the tail being most of it


def test_the_held_out_genomes_are_not_the_fitted_ones() -> None:
    assert not set(HELD_OUT) & set(MEASURED)
    assert len(HELD_OUT) == 8


@pytest.mark.parametrize("canonical", list(HELD_OUT))
def test_the_predictor_holds_out_of_sample(canonical: str) -> None:
    """On genomes not used in fitting: the head exactly, the tail within the same tolerance, the total within 1%."""
    genome = Genome.from_canonical(canonical)
    net = resolve(genome)
    fp32_head, fp32_tail, int8_head, int8_tail = HELD_OUT[canonical]
    cases: list[tuple[ArenaPrecision, int, int]] = [("fp32", fp32_head, fp32_tail), ("int8", int8_head, int8_tail)]
    for precision, head, tail in cases:
        assert predicted_arena_head_bytes(net, precision) == head, precision
        predicted = predicted_arena_tail_bytes(net, precision)
        assert abs(predicted - tail) <= TAIL_TOLERANCE * tail, (precision, predicted, tail)
        assert abs(predicted_arena_bytes(genome, precision) - (head + tail)) <= 0.01 * (head + tail)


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
