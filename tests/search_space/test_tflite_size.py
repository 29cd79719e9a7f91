"""The torch-free predictor of the ``.tflite`` file size (search_space.tflite_size).

The golden sizes are those of real files: networks exported by worker/tflite (TensorFlow
2.21, Keras 3.16) with random weights and BN statistics, measured by
``benchmarks/bench_tflm.py`` (the commands are named at each table). What the predictor counts
(tensor data, quantization parameters, names, shapes) is exact; the flatbuffer's own overhead
is fitted (:data:`search_space.tflite_size.OVERHEAD_FIT`), so it is checked on genomes outside
its fit too (:data:`HELD_OUT`).
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable

import pytest
from hypothesis import given, settings

from search_space.arena import ArenaPrecision, tflite_ops
from search_space.cost import genome_cost
from search_space.genome import Block, Genome
from search_space.resolve import resolve
from search_space.tflite_size import (
    TFLiteGraph,
    TFLiteTensor,
    counted_tflite_bytes,
    predicted_tflite_bytes,
    tflite_graph,
)
from testkit.genomes import CONTRACT_GENOME, HAND
from tests.search_space.strategies import genomes

PRECISIONS: tuple[ArenaPrecision, ...] = ("fp32", "int8")

TOLERANCE = 0.005
"""What these tests accept: 0.5 % of the file, in sample and out (issue 22's goal is 2 %; the fit's worst
residual is 0.18 %)."""
ONE_BY_ONE = "i32_h8" + "/e16_k3_s2_r6_f16" * 5
"""Five stride-2 blocks: what follows works at 1x1."""

# canonical → (fp32 bytes, int8 bytes) of the files worker/tflite wrote
MEASURED: dict[str, tuple[int, int]] = {
    HAND.canonical(): (14396, 15584),  # int8 is the larger file of a tiny network: quantization parameters
    Genome.from_dict(CONTRACT_GENOME).canonical(): (33616, 23568),
    "i33_h8/e16_k4_s2_hs_f16/e32_k3_s1_hs_f16/e32_k2_s2_r6_f24": (25408, 21336),
    "i32_h8/e16_k3_s2_r6_f16/e32_k3_s1_r6_f16/e32_k3_s2_r6_f24/e40_k3_s1_r6_f24/e40_k3_s2_hs_f24"
    "/e48_k3_s1_hs_f24/e48_k3_s2_hs_f24/e48_k3_s1_r6_f24": (87920, 60312),  # four residual ADDs
    # residual ADDs at 1x1: two of one width, two of two widths, one
    ONE_BY_ONE + "/e32_k3_s1_hs_f16/e32_k5_s1_r6_f16": (43800, 36656),
    ONE_BY_ONE + "/e32_k3_s1_r6_f16/e32_k5_s1_r6_f24/e40_k2_s1_r6_f24": (55512, 43832),
    ONE_BY_ONE + "/e32_k3_s1_r6_f16/e32_k5_s1_r6_f24": (44760, 36528),
    # no HARD_SWISH
    "i64_h30/e200_k7_s2_r6_f60/e240_k9_s1_r6_f60/e100_k5_s2_r6_f40/e120_k3_s1_r6_f40": (402928, 153072),
    # the high features are 1x1: no MEAN
    "i64_h29/e178_k4_s2_hs_f13/e120_k12_s1_r6_f41/e223_k8_s2_hs_f54/e15_k9_s1_hs_f53/e225_k11_s2_r6_f18"
    "/e136_k5_s1_r6_f42/e243_k10_s2_r6_f33/e139_k7_s2_hs_f25/e176_k10_s2_r6_f32": (871080, 324096),
}
"""Genomes the overhead fit used (with 36 random ones), measured by ``benchmarks/bench_tflm.py --genome G ...``
for each of them (:data:`search_space.tflite_size.OVERHEAD_FIT` names the whole fit)."""

HELD_OUT: dict[str, tuple[int, int]] = {
    "i34_h27/e35_k5_s2_hs_f35/e223_k2_s2_r6_f62": (123140, 55656),
    "i62_h5/e232_k2_s2_r6_f38/e15_k8_s2_r6_f26": (60340, 36912),
    "i34_h21/e101_k11_s2_r6_f39/e128_k3_s1_r6_f18/e44_k10_s2_r6_f46": (148184, 63656),
    "i40_h15/e8_k7_s2_r6_f20/e78_k8_s1_r6_f54/e156_k5_s2_r6_f19/e159_k2_s2_hs_f17": (149300, 72536),
    "i50_h15/e220_k9_s2_hs_f28/e226_k4_s2_hs_f22": (173000, 76608),
    "i64_h11/e105_k2_s2_hs_f28/e147_k5_s2_r6_f61/e66_k8_s2_hs_f44": (143244, 65784),
    "i32_h21/e75_k4_s1_hs_f28/e172_k6_s2_hs_f38/e46_k3_s2_hs_f26/e160_k6_s2_r6_f41": (186908, 86288),
    "i40_h22/e89_k7_s1_hs_f26/e126_k4_s2_r6_f54/e21_k5_s2_hs_f42/e143_k4_s1_r6_f27/e64_k4_s2_r6_f46"
    "/e13_k10_s2_hs_f59": (199164, 95816),
}
"""Genomes the fit never saw: of the verification run ``benchmarks/bench_tflm.py --genomes 100 --seed 4 --results``
(benchmarks/results/tflm-20261218-0236.json), the four predicted worst in int8, then the four next worst in fp32."""

TRAINED: dict[str, tuple[int, int]] = {
    "i32_h10/e8_k3_s2_r6_f8/e194_k6_s2_r6_f8/e141_k6_s1_hs_f8": (83308, 48976),
    "i32_h4/e214_k3_s2_r6_f8/e27_k3_s1_hs_f8/e83_k3_s2_r6_f8/e83_k3_s1_r6_f8": (51236, 45920),
}
"""The demo's two final models, trained, exported by the worker itself (``final.measured`` in
benchmarks/results/demo-20261217-2320.json, ``benchmarks/bench_demo.py``): the size does not depend on the weights."""


@pytest.mark.parametrize("canonical", list(MEASURED))
def test_the_fitted_genomes_files_are_predicted_closely(canonical: str) -> None:
    """In sample: these genomes are among those the overhead was fitted on (out of sample: :data:`HELD_OUT`)."""
    genome = Genome.from_canonical(canonical)
    for precision, measured in zip(PRECISIONS, MEASURED[canonical], strict=True):
        predicted = predicted_tflite_bytes(genome, precision)
        assert abs(predicted - measured) <= TOLERANCE * measured, (precision, predicted, measured)


def test_the_held_out_genomes_are_not_the_fitted_ones() -> None:
    assert not set(HELD_OUT) & set(MEASURED)
    assert len(HELD_OUT) == 8


@pytest.mark.parametrize("canonical", list(HELD_OUT))
def test_the_predictor_holds_out_of_sample(canonical: str) -> None:
    genome = Genome.from_canonical(canonical)
    for precision, measured in zip(PRECISIONS, HELD_OUT[canonical], strict=True):
        predicted = predicted_tflite_bytes(genome, precision)
        assert abs(predicted - measured) <= TOLERANCE * measured, (precision, predicted, measured)


@pytest.mark.parametrize("canonical", list(TRAINED))
def test_the_predictor_holds_for_trained_final_models(canonical: str) -> None:
    genome = Genome.from_canonical(canonical)
    for precision, measured in zip(PRECISIONS, TRAINED[canonical], strict=True):
        predicted = predicted_tflite_bytes(genome, precision)
        assert abs(predicted - measured) <= TOLERANCE * measured, (precision, predicted, measured)


def _data(tensors: tuple[TFLiteTensor, ...], precision: ArenaPrecision, role: str) -> int:
    return sum(t.data_bytes(precision) for t in tensors if t.role == role)


def test_hand_genome_tensors_are_the_files() -> None:
    """HAND's files (``bench_tflm.py --genome`` HAND, read with TensorFlow's flatbuffer schema): 50 tensors, 21 ops,
    28 tensors with data (5,224 bytes in fp32, 1,732 in int8) and 298 quantization channels in int8."""
    net = resolve(HAND)
    graph = tflite_graph(net)
    assert len(graph.tensors) == 50 and len(graph.op_kinds) == 21 == len(tflite_ops(net))
    assert sum(1 for t in graph.tensors if t.role != "activation") == 28
    assert sum(t.data_bytes("fp32") for t in graph.tensors) == 5224
    assert sum(t.data_bytes("int8") for t in graph.tensors) == 1732
    assert sum(t.quantization_channels("int8") for t in graph.tensors) == 298
    assert sum(t.quantization_channels("fp32") for t in graph.tensors) == 0
    assert len({t.name for t in graph.tensors}) == len(graph.tensors)  # the converter's names are unique


def test_the_weights_are_the_folded_parameters() -> None:
    """fp32 weights and biases are the trained parameters with each BN folded into its convolution
    (a BN's two per-channel parameters become one bias) and a zero bias for the gate; int8 weights take one byte."""
    net = resolve(HAND)
    graph = tflite_graph(net)
    bn_channels = sum(2 * b.expand_filters + b.out_channels for b in net.blocks) + net.head_filters
    folded = genome_cost(HAND).params - bn_channels + net.head_filters
    weights_and_biases = _data(graph.tensors, "fp32", "weight") + _data(graph.tensors, "fp32", "bias")
    assert weights_and_biases == 4 * folded
    assert _data(graph.tensors, "fp32", "weight") == 4 * _data(graph.tensors, "int8", "weight")
    assert _data(graph.tensors, "int8", "bias") == _data(graph.tensors, "fp32", "bias")  # int32 and float32


def _after_one_by_one(blocks: str) -> TFLiteGraph:
    return tflite_graph(resolve(Genome.from_canonical(ONE_BY_ONE + blocks)))


def _shape_constants(graph: TFLiteGraph) -> list[str]:
    return [t.name for t in graph.tensors if t.role == "constant" and t.shape == (1,)]


def test_residual_adds_at_1x1_become_a_reshape_and_an_add() -> None:
    """As the converter wrote them (``bench_tflm.py --genome`` of these): two residual ADDs at 1x1 of one width
    share one shape constant; of two widths, or alone, each has its own, named after its squeeze."""
    same = _after_one_by_one("/e32_k3_s1_hs_f16/e32_k5_s1_r6_f16")
    assert same.op_kinds.count("RESHAPE") == 2
    assert _shape_constants(same) == ["arith.constant"]
    assert "arith.constant1" in {t.name for t in same.tensors}  # the gate's zero bias comes after it
    widths = _after_one_by_one("/e32_k3_s1_r6_f16/e32_k5_s1_r6_f24/e40_k2_s1_r6_f24")
    assert _shape_constants(widths) == ["affordance_net/b5_add/Squeeze", "affordance_net/b7_add/Squeeze"]
    assert _shape_constants(_after_one_by_one("/e32_k3_s1_r6_f16/e32_k5_s1_r6_f24")) == [
        "affordance_net/b5_add/Squeeze"]
    assert len(same.tensors) == 88 and len(widths.tensors) == 96  # as in the files


def test_genome_and_resolved_network_give_the_same_figure() -> None:
    for precision in PRECISIONS:
        by_genome = predicted_tflite_bytes(HAND, precision)
        assert isinstance(by_genome, int)
        assert by_genome == predicted_tflite_bytes(resolve(HAND), precision)


def _widened(genome: Genome, change: Callable[[Block], Block]) -> Genome:
    blocks = list(genome.blocks)
    blocks[0] = change(blocks[0])
    return Genome(input_size=genome.input_size, head_filters=genome.head_filters, blocks=tuple(blocks))


@settings(max_examples=60, deadline=None)
@given(genomes())
def test_sizes_are_bytes_above_the_data_and_grow_with_the_network(genome: Genome) -> None:
    net = resolve(genome)
    graph = tflite_graph(net)
    wider = _widened(genome, lambda b: Block(b.expand_filters + 8, b.kernel_size, b.stride, b.activation, b.filters))
    for precision in PRECISIONS:
        size = predicted_tflite_bytes(net, precision)
        data = sum(t.data_bytes(precision) for t in graph.tensors)
        assert data < counted_tflite_bytes(graph, precision) < size
        assert predicted_tflite_bytes(wider, precision) > size
    # What is counted differs only in the weights (4 bytes an element in fp32, 1 in int8) and int8's
    # quantization parameters (12 bytes a channel)
    weights = sum(t.elements for t in graph.tensors if t.role == "weight")
    channels = sum(t.quantization_channels("int8") for t in graph.tensors)
    assert counted_tflite_bytes(graph, "fp32") - counted_tflite_bytes(graph, "int8") == 3 * weights - 12 * channels
    assert len({t.name for t in graph.tensors}) == len(graph.tensors)


def test_the_predictor_imports_no_torch() -> None:
    program = ("import json, sys\n"
               "from search_space.tflite_size import predicted_tflite_bytes\n"
               "from search_space.genome import Genome\n"
               "predicted_tflite_bytes(Genome.from_canonical(sys.argv[1]), 'int8')\n"
               "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'tensorflow', "
               "'keras', 'numpy'))))")
    out = subprocess.run([sys.executable, "-c", program, Genome.from_dict(CONTRACT_GENOME).canonical()],
                         capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.splitlines()[-1]) == []
