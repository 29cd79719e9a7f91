"""A trained PyTorch network → fp32 and full-int8 ``.tflite`` flatbuffers, fp32 checked against PyTorch.

The route: the Keras rebuild (:mod:`worker.tflite.keras_model`) is traced by a ``tf.function``
with a fixed ``(1, S, S, 3)`` input signature, frozen with ``convert_variables_to_constants_v2``
(an unfrozen graph gives NaN outputs and fails int8 calibration), and handed to
``TFLiteConverter.from_concrete_functions``. int8 is full-integer post-training quantisation
(``TFLITE_BUILTINS_INT8``, int8 input and output) calibrated on the caller's images. The fp32
flatbuffer is run in LiteRT on the check inputs and compared with PyTorch.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from search_space.genome import Genome
from worker.tflite.deps import require
from worker.tflite.keras_model import build_keras_model

MAX_ABS_DIFF = 1e-4
"""Largest absolute difference of fp32 TFLite logits from PyTorch's that an export always accepts."""
FP32_NOISE_FACTOR = 10.0
"""Above :data:`MAX_ABS_DIFF`, an export is still accepted within this many times PyTorch's own float32 error.

Some networks amplify float32 rounding (a BN over a nearly constant channel multiplies it by up
to ``1 / sqrt(eps)``): there PyTorch's float32 logits are themselves 1e-4 or more away from the
network's exact (float64) function, and TFLite's cannot be closer. A layout or folding bug is
off by orders of magnitude more."""


@dataclass(frozen=True)
class TFLiteModels:
    fp32: bytes
    int8: bytes
    fp32_max_abs_diff: float
    """LiteRT fp32 vs PyTorch logits on the check inputs (PyTorch evaluated in float64)."""
    checked_inputs: int


def _nhwc(images: np.ndarray, input_size: int, what: str) -> np.ndarray:
    """Float32 NCHW ``(N, 3, S, S)`` → contiguous NHWC, shape-checked."""
    a = np.asarray(images)
    if a.ndim != 4 or a.shape[1:] != (3, input_size, input_size) or a.shape[0] < 1:
        raise ValueError(f"{what}: expected float32 NCHW (N, 3, {input_size}, {input_size}), got {a.shape}")
    return np.ascontiguousarray(a.transpose(0, 2, 3, 1), dtype=np.float32)


def frozen_function(kmodel: Any, input_size: int) -> Any:
    """The Keras model as a frozen concrete function of one ``(1, S, S, 3)`` float32 input."""
    tf = require("tensorflow")
    convert_to_constants = require("tensorflow.python.framework.convert_to_constants")

    @tf.function(input_signature=[tf.TensorSpec((1, input_size, input_size, 3), tf.float32, name="input")])
    def forward(x: Any) -> Any:
        return kmodel(x, training=False)

    return convert_to_constants.convert_variables_to_constants_v2(forward.get_concrete_function())


def to_tflite(frozen: Any, representative: np.ndarray | None = None) -> bytes:
    """Convert a frozen function: fp32 when ``representative`` is None, else full int8 calibrated on it (NHWC)."""
    tf = require("tensorflow")
    converter = tf.lite.TFLiteConverter.from_concrete_functions([frozen])
    if representative is not None:
        samples = representative

        def dataset() -> Iterator[list[np.ndarray]]:
            for image in samples:
                yield [image[None]]

        converter.optimizations = [tf.lite.Optimize.DEFAULT]
        converter.representative_dataset = dataset
        converter.target_spec.supported_ops = [tf.lite.OpsSet.TFLITE_BUILTINS_INT8]
        converter.inference_input_type = tf.int8
        converter.inference_output_type = tf.int8
    with warnings.catch_warnings():
        # The converter's note that int8 inputs carry no min/max statistics is about QAT graphs, not this one.
        warnings.filterwarnings("ignore", message="Statistics for quantized inputs were expected")
        return bytes(converter.convert())


def run_litert(model: bytes, inputs_nhwc: np.ndarray) -> np.ndarray:
    """Run an fp32 ``.tflite`` in LiteRT on each NHWC image; logits NHWC ``(N, m, m, 3)``."""
    litert = require("ai_edge_litert.interpreter")
    interpreter = litert.Interpreter(model_content=model)
    interpreter.allocate_tensors()
    [inp] = interpreter.get_input_details()
    [out] = interpreter.get_output_details()
    outputs = []
    for image in inputs_nhwc:
        interpreter.set_tensor(inp["index"], image[None])
        interpreter.invoke()
        outputs.append(np.array(interpreter.get_tensor(out["index"])[0]))
    return np.stack(outputs)


def reference_logits(model: nn.Module, images: np.ndarray) -> np.ndarray:
    """``model``'s logits on float32 NCHW ``images``, computed in float64 (a copy of the model is cast).

    The export is judged against the network's exact function, not against PyTorch's own float32
    rounding: a BN whose running variance is tiny (a nearly dead channel) multiplies float32
    rounding by up to ``1 / sqrt(eps)`` ≈ 316, and PyTorch's float32 (conv, then BN) and TFLite's
    (BN folded into the conv) round differently, so they can disagree by more than either errs.
    """
    net = copy.deepcopy(model).eval().to(torch.float64)
    with torch.inference_mode():
        x = torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32)).to(torch.float64)
        return np.asarray(net(x).numpy(), dtype=np.float64)


def export_tflite(
    model: nn.Module, genome: Genome, check_inputs: np.ndarray, representative: np.ndarray
) -> TFLiteModels:
    """Export ``model`` (an ``AffordanceNet`` of ``genome``) to fp32 and full-int8 TFLite.

    ``check_inputs`` and ``representative`` are float32 NCHW ``(N, 3, S, S)`` in [-1, 1]: the
    first are run through the fp32 flatbuffer in LiteRT and through PyTorch (in float64, see
    :func:`reference_logits`), and a max absolute difference above :data:`MAX_ABS_DIFF` (and
    above :data:`FP32_NOISE_FACTOR` times PyTorch's own float32 error on those inputs) raises
    ``RuntimeError``; the second calibrate the
    int8 quantisation. Raises :class:`~worker.tflite.deps.TFLiteUnavailable` without the extra.
    """
    size = genome.input_size
    check = _nhwc(check_inputs, size, "check_inputs")
    calib = _nhwc(representative, size, "representative")
    net = copy.deepcopy(model).eval().to(memory_format=torch.contiguous_format)  # type: ignore[call-overload]
    frozen = frozen_function(build_keras_model(net, genome), size)
    fp32 = to_tflite(frozen)
    expected = reference_logits(net, check_inputs)
    got = run_litert(fp32, check).transpose(0, 3, 1, 2)
    if got.shape != expected.shape:
        raise RuntimeError(f"fp32 TFLite logits have shape {got.shape}, PyTorch {expected.shape}")
    diff = float(np.max(np.abs(got - expected)))
    if not diff <= MAX_ABS_DIFF:  # NaN fails too
        with torch.inference_mode():
            torch32 = net(torch.from_numpy(np.ascontiguousarray(check_inputs, dtype=np.float32))).numpy()
        noise = float(np.max(np.abs(torch32 - expected)))
        if not diff <= FP32_NOISE_FACTOR * noise:
            raise RuntimeError(
                f"fp32 TFLite output differs from PyTorch by {diff:.3g} (allowed {MAX_ABS_DIFF}, or "
                f"{FP32_NOISE_FACTOR:g} x PyTorch's own float32 error {noise:.3g})"
            )
    int8 = to_tflite(frozen, calib)
    return TFLiteModels(fp32=fp32, int8=int8, fp32_max_abs_diff=diff, checked_inputs=int(check.shape[0]))
