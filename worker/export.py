"""ONNX export of a trained network, verified against onnxruntime."""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch
from torch import nn

MAX_ABS_DIFF = 1e-4
OPSET = 17


def export_onnx(model: nn.Module, input_size: int, sample: torch.Tensor, path: Path) -> dict[str, float | int]:
    """Write ``model`` to ``path`` (input ``input`` NCHW float32, output ``logits``, dynamic batch).

    The export is run on ``sample`` with onnxruntime and compared with PyTorch; a max
    absolute difference above :data:`MAX_ABS_DIFF` raises ``RuntimeError``.
    """
    net = copy.deepcopy(model).eval()
    for tensor in [*net.parameters(), *net.buffers()]:
        tensor.data = tensor.data.contiguous()
    dummy = torch.zeros(1, 3, input_size, input_size)
    tmp = path.with_suffix(".onnx.tmp")
    with warnings.catch_warnings():  # the TorchScript exporter's constant-folding notes are not actionable
        warnings.simplefilter("ignore")
        torch.onnx.export(
            net, (dummy,), str(tmp), input_names=["input"], output_names=["logits"], opset_version=OPSET,
            dynamic_axes={"input": {0: "batch"}, "logits": {0: "batch"}}, dynamo=False,
        )
    x = sample.contiguous().to(torch.float32)
    with torch.inference_mode():
        expected = net(x).numpy()
    session = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"])
    got = session.run(["logits"], {"input": x.numpy()})[0]
    diff = float(np.max(np.abs(got - expected)))
    if not diff <= MAX_ABS_DIFF:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"{path}: ONNX output differs from PyTorch by {diff:.3g} (allowed {MAX_ABS_DIFF})")
    tmp.replace(path)
    return {"max_abs_diff": diff, "checked_batch": int(x.shape[0]), "opset": OPSET}
