"""The TFLite stage of a final training: fp32 and int8 ``.tflite`` files, run by TensorFlow Lite Micro.

After the ONNX export, the trained network is converted to TFLite twice (:mod:`worker.tflite`):
float32, checked against PyTorch on test crops, and full-integer int8 post-training
quantization with training crops as the representative set. Both files are then loaded
in the TensorFlow Lite Micro interpreter (the ``tflite-micro`` package runs TFLM on the
host) and every test crop is run through them: their test accuracy per class, and the arena
bytes TFLM allocates and the file's flash size, are what ``final.measured`` reports.

The TensorFlow side is the optional extra ``affnas[tflite]``. Where a worker lacks it the
final model still succeeds with its PyTorch and ONNX files, and the stage records
``status: unavailable`` with the reason (``GET /searches/{id}`` shows it); where a
conversion fails, ``status: failed`` with the error. Neither is silent.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, ParamSpec

import numpy as np
import torch
from torch import nn

from core.artifacts import ARTIFACT_FILES, TFLITE_ARTIFACTS
from core.states import TFLiteStatus
from search_space.arena import predicted_arena_bytes
from search_space.cost import genome_cost
from search_space.genome import Genome
from worker.metrics import confusion_matrix, per_class_accuracy

REPRESENTATIVE_CROPS = 128
"""Training crops (an evenly spaced subset) the int8 quantization is calibrated on."""
CHECK_CROPS = 16
"""Test crops the fp32 file is checked on against PyTorch (the conversion's own check)."""
NATIVE_OUTPUT_CHARS = 4000
"""How much of the end of TensorFlow's native stderr output the stage logs."""

log = logging.getLogger(__name__)
P = ParamSpec("P")


def evenly_spaced(n: int, k: int) -> torch.Tensor:
    """``min(n, k)`` indices spread evenly over ``range(n)``."""
    return torch.from_numpy(np.unique(np.linspace(0, n - 1, num=min(n, k)).round().astype(np.int64)))


def _native_output_logged(stage: Callable[P, dict[str, Any]]) -> Callable[P, dict[str, Any]]:
    """Run ``stage`` with file descriptor 2 captured, and log what TensorFlow's native code printed there
    (start-up notes, the quantizer's) as one line: the worker's log stays JSON lines."""

    @functools.wraps(stage)
    def logged(*args: P.args, **kwargs: P.kwargs) -> dict[str, Any]:
        from worker.tflite.tflm import captured_fd2

        with captured_fd2() as native:
            result = stage(*args, **kwargs)
        text = native().strip()
        if text:
            log.info("TensorFlow's native output during the TFLite stage: %s", text[-NATIVE_OUTPUT_CHARS:])
        return result

    return logged


@_native_output_logged
def tflite_stage(
    model: nn.Module,
    genome: Genome,
    train_batch: Callable[[torch.Tensor], torch.Tensor],
    n_train: int,
    test_batch: Callable[[torch.Tensor], torch.Tensor],
    targets: np.ndarray,
    out_dir: Path,
) -> dict[str, Any]:
    """Export ``model`` to fp32 and int8 TFLite in ``out_dir`` and measure both with TFLM on the test crops.

    ``train_batch`` / ``test_batch`` give float32 NCHW crops for sample indices; ``targets``
    are the test masks (``N x m x m`` class ids). Returns the final model's ``metrics["tflite"]``
    block; the files are written to ``out_dir``.
    """
    from worker.tflite import TFLiteUnavailable, export_tflite, run_tflm  # TensorFlow itself is imported lazily

    for kind in TFLITE_ARTIFACTS.values():  # an earlier attempt's files are never taken for this one's
        (out_dir / ARTIFACT_FILES[kind].name).unlink(missing_ok=True)
    net = model.eval()
    n_test = int(targets.shape[0])
    if n_test == 0:
        return {"status": TFLiteStatus.FAILED.value, "error": "the test split is empty: nothing to run TFLM on"}
    representative = _numpy(train_batch(evenly_spaced(n_train, REPRESENTATIVE_CROPS)))
    test_inputs = _numpy(test_batch(torch.arange(n_test)))
    check = test_inputs[:CHECK_CROPS]
    try:
        models = export_tflite(net, genome, check, representative)
    except TFLiteUnavailable as exc:
        return {"status": TFLiteStatus.UNAVAILABLE.value, "reason": str(exc)}
    except Exception as exc:  # a conversion that fails is recorded with its reason; the ONNX model stands
        return {"status": TFLiteStatus.FAILED.value, "error": f"{type(exc).__name__}: {exc}"[:2000]}
    measured: dict[str, dict[str, int]] = {}
    precisions: dict[str, dict[str, Any]] = {}
    cost = genome_cost(genome)
    for precision, content in (("fp32", models.fp32), ("int8", models.int8)):
        kind = TFLITE_ARTIFACTS[precision]
        (out_dir / ARTIFACT_FILES[kind].name).write_bytes(content)
        run = run_tflm(content, test_inputs)  # one interpreter, every test crop
        preds = run.logits.argmax(axis=1)
        measured[precision] = {"arena_bytes": run.arena_bytes, "flash_bytes": run.flash_bytes}
        precisions[precision] = {
            "test_accuracy": per_class_accuracy(confusion_matrix(targets, preds)),
            "arena_head_bytes": run.arena_head_bytes,
            "arena_tail_bytes": run.arena_tail_bytes,
            "seconds_per_invoke_host": run.seconds_per_invoke,
        }
    return {
        "status": TFLiteStatus.EXPORTED.value,
        "measured": measured,
        "predicted": {"peak_ram_bytes": cost.peak_ram_bytes, "flash_bytes": cost.flash_bytes,
                      "fp32_arena_bytes": predicted_arena_bytes(genome, "fp32"),
                      "int8_arena_bytes": predicted_arena_bytes(genome, "int8")},
        "fp32_max_abs_diff": models.fp32_max_abs_diff,
        "checked_inputs": models.checked_inputs,
        "representative_crops": int(representative.shape[0]),
        "tflm_test_crops": n_test,
        **precisions,
        "how": "TFLite from a Keras model of the same resolved shapes with the trained weights; int8: full-integer "
               "post-training quantization (int8 input and output) calibrated on training crops; every test crop "
               "run by TensorFlow Lite Micro on the host; arena bytes as TFLM's allocator reports them",
    }


def _numpy(x: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(x.detach().to(torch.float32).contiguous().numpy())
