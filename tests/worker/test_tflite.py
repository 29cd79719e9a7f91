"""TFLite export (fp32, full int8) of the search space's networks and their run in TFLM's host interpreter.

The models have random weights, random BN affine parameters and BN statistics taken from
random inputs (so BN is far from the identity and a wrong fold or layout fails), and are
compared with the same PyTorch model evaluated in float64. The fast subset converts one
genome (odd input, even kernel, hard-swish and relu6, a shortcut); the slow one spans the space.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from search_space.arena import ArenaPrecision, predicted_arena_head_bytes, predicted_arena_tail_bytes
from search_space.build import build_model
from search_space.genome import Block, Genome
from search_space.resolve import resolve
from search_space.space import DEFAULT_SPACE, minimal_parent
from search_space.tflite_size import predicted_tflite_bytes
from testkit.networks import randomized_model
from worker.tflite import MAX_ABS_DIFF, TFLiteModels, TFLiteUnavailable, export_tflite, measure_file, run_tflm
from worker.tflite.convert import reference_logits
from worker.tflite.tflm import AllocationReportError, captured_fd2, parse_allocations

EXTRA_MODULES = ("tensorflow", "keras", "ai_edge_litert", "tflite_micro")
"""The ``tflite`` extra. ``scripts/setup`` installs it: without it these tests fail (they do not skip)."""

TFLITE_SIZE_TOLERANCE = 0.02
"""search_space.tflite_size predicts each file within this share of its size (issue 22's goal)."""
INT8_ARGMAX_AGREEMENT = 0.7
"""Share of pixels whose int8 class equals the fp32 class, at least. Random-weight networks have
close logits (the benchmark's median is about 0.94, its worst 0.83); a broken quantisation or a
wrong layout gives about 1/3."""

FAST = Genome.from_canonical("i33_h8/e16_k4_s2_hs_f16/e32_k3_s1_hs_f16/e32_k2_s2_r6_f24")
"""Odd input (33 → logits 17x17), an even kernel, a shortcut, both activations."""


def randomized(genome: Genome, seed: int = 0) -> torch.nn.Module:
    model = randomized_model(genome, seed)
    bn = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    variances = [m.running_var for m in bn if m.running_var is not None]
    assert len(variances) == len(bn) and all(float((v - 1).abs().max()) > 0.1 for v in variances)  # far from 1
    return model


def images(genome: Genome, n: int, seed: int) -> np.ndarray:
    s = genome.input_size
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3, s, s)).astype(np.float32)


@dataclasses.dataclass
class Exported:
    genome: Genome
    model: torch.nn.Module
    inputs: np.ndarray
    models: TFLiteModels


def export(genome: Genome, seed: int = 0) -> Exported:
    model = randomized(genome, seed)
    inputs = images(genome, 3, seed)
    return Exported(genome, model, inputs, export_tflite(model, genome, inputs, images(genome, 8, seed + 1)))


def check_exported(e: Exported) -> None:
    """Everything the export and TFLM promise, for one genome."""
    m = resolve(e.genome).mask_size
    assert e.models.checked_inputs == len(e.inputs)
    assert 0 <= e.models.fp32_max_abs_diff <= MAX_ABS_DIFF
    expected = reference_logits(e.model, e.inputs)
    assert expected.shape == (len(e.inputs), 3, m, m)
    fp32 = run_tflm(e.models.fp32, e.inputs)
    int8 = run_tflm(e.models.int8, e.inputs)
    for run, data in ((fp32, e.models.fp32), (int8, e.models.int8)):
        assert run.logits.shape == expected.shape and run.logits.dtype == np.float32
        assert run.arena_bytes > 0 and run.arena_head_bytes > 0 and run.arena_tail_bytes > 0
        assert run.arena_head_bytes + run.arena_tail_bytes == run.arena_bytes
        assert run.flash_bytes == len(data)
        assert run.seconds_per_invoke > 0
    assert float(np.max(np.abs(fp32.logits - expected))) <= MAX_ABS_DIFF
    agreement = float(np.mean(int8.logits.argmax(1) == fp32.logits.argmax(1)))
    assert agreement >= INT8_ARGMAX_AGREEMENT, agreement
    # int8 logits are near fp32's on the scale of the logits (a wrong scale or zero point is far off)
    spread = float(np.ptp(fp32.logits))
    assert float(np.mean(np.abs(int8.logits - fp32.logits))) <= 0.1 * spread
    # the activation arena is 4x smaller in int8, and search_space.arena predicts TFLM's plan exactly
    net = resolve(e.genome)
    assert fp32.arena_head_bytes == predicted_arena_head_bytes(net, "fp32")
    assert int8.arena_head_bytes == predicted_arena_head_bytes(net, "int8")
    for run, precision in ((fp32, "fp32"), (int8, "int8")):
        tail = predicted_arena_tail_bytes(net, precision)  # type: ignore[arg-type]
        assert abs(run.arena_tail_bytes - tail) <= 0.05 * run.arena_tail_bytes
    # and search_space.tflite_size predicts both files' sizes
    files: list[tuple[bytes, ArenaPrecision]] = [(e.models.fp32, "fp32"), (e.models.int8, "int8")]
    for data, precision in files:
        predicted = predicted_tflite_bytes(net, precision)
        assert abs(predicted - len(data)) <= TFLITE_SIZE_TOLERANCE * len(data), (precision, predicted, len(data))


# -- fast: one genome ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fast() -> Exported:
    missing = [m for m in EXTRA_MODULES if importlib.util.find_spec(m) is None]
    assert not missing, f"the tflite extra is not installed ({missing}): run scripts/setup"
    return export(FAST)


def test_fast_genome_exports_and_runs_in_tflm(fast: Exported) -> None:
    check_exported(fast)


def test_the_flatbuffers_hold_the_expected_ops(fast: Exported) -> None:
    from ai_edge_litert.interpreter import Interpreter

    for data in (fast.models.fp32, fast.models.int8):
        ops = [op["op_name"] for op in Interpreter(model_content=data)._get_ops_details()]
        assert ops.count("HARD_SWISH") == 4  # two hard-swish blocks, two activations each: one op each
        assert "RESIZE_BILINEAR" in ops and "LOGISTIC" in ops and "MEAN" in ops
        assert not {"QUANTIZE", "DEQUANTIZE"} & set(ops)  # full int8: int8 in, int8 out
    int8 = Interpreter(model_content=fast.models.int8)
    assert int8.get_input_details()[0]["dtype"] == np.int8 and int8.get_output_details()[0]["dtype"] == np.int8


def test_export_refuses_a_model_that_differs_from_pytorch(fast: Exported, monkeypatch: pytest.MonkeyPatch) -> None:
    import worker.tflite.convert as convert

    real = convert.run_litert
    monkeypatch.setattr(convert, "run_litert", lambda model, x: real(model, x) + 10 * MAX_ABS_DIFF)
    with pytest.raises(RuntimeError, match="differs from PyTorch"):
        export_tflite(fast.model, FAST, fast.inputs[:1], fast.inputs[:1])


def test_export_refuses_inputs_of_another_shape(fast: Exported) -> None:
    with pytest.raises(ValueError, match="check_inputs"):
        export_tflite(fast.model, FAST, fast.inputs[:, :, :32, :32], fast.inputs)


def test_measure_file_runs_a_tflite_file(fast: Exported, tmp_path: Path) -> None:
    path = tmp_path / "model_int8.tflite"
    path.write_bytes(fast.models.int8)
    measured = measure_file(path, invokes=2)
    assert set(measured) == {"latency_s", "ram_bytes", "flash_bytes"}
    assert measured["flash_bytes"] == len(fast.models.int8)
    assert measured["ram_bytes"] == run_tflm(fast.models.int8, fast.inputs[:1]).arena_bytes
    assert measured["latency_s"] > 0


# -- the extra missing -------------------------------------------------------------------------
@pytest.mark.parametrize("missing", ["tensorflow", "keras", "tflite_micro"])
def test_a_missing_extra_names_it(missing: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, missing, None)  # `import missing` now raises ImportError
    model = build_model(FAST).eval()
    x = images(FAST, 1, 0)
    with pytest.raises(TFLiteUnavailable, match=r"pip install 'affnas\[tflite\]'") as info:
        if missing == "tflite_micro":
            run_tflm(b"not a model", x)
        else:
            export_tflite(model, FAST, x, x)
    assert isinstance(info.value, RuntimeError) and missing in str(info.value)


# -- the allocation report -----------------------------------------------------------------------
REPORT = """[RecordingMicroAllocator] Arena allocation total 42016 bytes
[RecordingMicroAllocator] Arena allocation head 34848 bytes
[RecordingMicroAllocator] Arena allocation tail 7168 bytes
[RecordingMicroAllocator] 'TfLiteEvalTensor data' used 1248 bytes with alignment overhead (requested 1248 bytes """ \
    """for 52 allocations)
"""


def test_parse_allocations_reads_the_arena_lines() -> None:
    found = parse_allocations(REPORT)
    assert (found["total"], found["head"], found["tail"]) == (42016, 34848, 7168)
    assert found["TfLiteEvalTensor data"] == 1248


@pytest.mark.parametrize("text", ["", "Failed starting model allocation.\n", REPORT.replace("tail", "tale")])
def test_parse_allocations_fails_loudly_without_them(text: str) -> None:
    with pytest.raises(AllocationReportError, match="print_allocations"):
        parse_allocations(text)


def test_captured_fd2_captures_and_restores_file_descriptor_2() -> None:
    before = os.fstat(2)
    with captured_fd2() as read:
        os.write(2, b"[RecordingMicroAllocator] Arena allocation total 1 bytes\n")
    assert "total 1 bytes" in read()
    after = os.fstat(2)
    assert (before.st_dev, before.st_ino) == (after.st_dev, after.st_ino)
    with pytest.raises(KeyError), captured_fd2():
        raise KeyError("restored on errors too")
    assert os.fstat(2).st_ino == before.st_ino


# -- slow: genomes spanning the space ---------------------------------------------------------------
def _block(e: int, k: int, s: int, act: str, f: int) -> Block:
    return Block(expand_filters=e, kernel_size=k, stride=s, activation=act, filters=f)  # type: ignore[arg-type]


SPAN = {
    "minimal": minimal_parent(DEFAULT_SPACE),
    "odd_input_all_kernels": Genome(input_size=47, head_filters=13, blocks=(
        _block(24, 2, 1, "hard_swish", 12), _block(40, 5, 2, "relu6", 20), _block(48, 6, 1, "hard_swish", 20),
        _block(56, 7, 1, "relu6", 20), _block(64, 12, 2, "hard_swish", 28), _block(72, 11, 1, "relu6", 28),
    )),
    "high_tap_1x1": Genome(input_size=34, head_filters=6, blocks=(
        _block(16, 3, 2, "relu6", 16), _block(32, 4, 2, "hard_swish", 24), _block(32, 3, 2, "relu6", 24),
        _block(40, 3, 2, "hard_swish", 32), _block(48, 3, 2, "relu6", 32), _block(48, 3, 2, "hard_swish", 32),
    )),
    # residual ADDs at 1x1 of two widths: the converter turns each into a RESHAPE and an ADD with its own constant
    "residuals_at_1x1": Genome.from_canonical(
        "i32_h8" + "/e16_k3_s2_r6_f16" * 5 + "/e32_k3_s1_r6_f16/e32_k5_s1_hs_f24/e40_k2_s1_r6_f24"),
    "large": Genome(input_size=64, head_filters=32, blocks=tuple(
        _block(256 - 8 * i, 12 - i % 11, 2 if i in (1, 3) else 1, ("relu6", "hard_swish")[i % 2], 64)
        for i in range(20)
    )),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SPAN))
def test_genomes_across_the_space_export_and_run(name: str) -> None:
    check_exported(export(SPAN[name], seed=len(name)))
