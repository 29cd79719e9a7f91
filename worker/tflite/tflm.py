"""Running a ``.tflite`` in the TensorFlow Lite Micro host interpreter, and reading its arena.

TFLM's ``RecordingMicroAllocator`` reports what it allocated only through
``print_allocations()``, which its C++ writes to file descriptor 2. :func:`captured_fd2`
redirects that descriptor to a temporary file for the call (flushing both sides first,
restoring it in ``finally``) and :func:`parse_allocations` reads the lines::

    [RecordingMicroAllocator] Arena allocation total 42016 bytes
    [RecordingMicroAllocator] Arena allocation head 34848 bytes
    [RecordingMicroAllocator] Arena allocation tail 7168 bytes
    [RecordingMicroAllocator] 'Persistent buffer data' used 3352 bytes with alignment overhead (...)

*head* is the non-persistent (activation) arena the memory planner laid out, *tail* the
persistent allocations (tensor structs, node structs, op data such as int8 per-channel
multipliers); total = head + tail is what a board's ``tensor_arena`` must hold.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from worker.tflite.deps import require

ARENA_START_BYTES = 8 << 20
"""The first arena offered to TFLM (its default, 10x the model size, is too small for activations)."""
ARENA_MAX_BYTES = 1 << 30
"""Arena sizes grow 4x on an allocation failure up to this, then the failure is raised."""

_TOTAL = re.compile(r"Arena allocation (total|head|tail) (\d+) bytes")
_USED = re.compile(r"'([^']+)' used (\d+) bytes")


class AllocationReportError(RuntimeError):
    """``print_allocations()`` did not print the arena lines this module reads."""


@dataclass(frozen=True)
class TFLMRun:
    arena_bytes: int
    """Arena TFLM allocated in total (head + tail)."""
    arena_head_bytes: int
    arena_tail_bytes: int
    flash_bytes: int
    """Size of the ``.tflite`` flatbuffer, bytes."""
    logits: np.ndarray
    """Float32 NCHW ``(N, 3, m, m)``, dequantized for int8 models."""
    seconds_per_invoke: float
    """Host wall time of one ``invoke()``, median over the inputs."""
    allocations: dict[str, int] | None = None
    """Every figure of the allocation report (``total``, ``head``, ``tail`` and the persistent kinds)."""


def parse_allocations(text: str) -> dict[str, int]:
    """The byte counts of a ``print_allocations()`` report; raises :class:`AllocationReportError` without them."""
    found: dict[str, int] = {}
    for kind, value in _TOTAL.findall(text):
        found.setdefault(kind, int(value))
    missing = [k for k in ("total", "head", "tail") if k not in found]
    if missing:
        raise AllocationReportError(
            f"TFLM print_allocations() printed no 'Arena allocation {missing[0]} N bytes' line; got: {text[:500]!r}"
        )
    for kind, value in _USED.findall(text):
        found.setdefault(kind, int(value))
    return found


def _flush_c_stdio() -> None:
    # No libc symbol table (not Linux/macOS): nothing buffered that we could reach.
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextmanager
def captured_fd2() -> Iterator[Callable[[], str]]:
    """Redirect file descriptor 2 to a temporary file; the yielded function returns what was written."""
    sys.stderr.flush()
    _flush_c_stdio()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        text: list[str] = []
        try:
            os.dup2(tmp.fileno(), 2)
            yield lambda: "".join(text)
        finally:
            sys.stderr.flush()
            _flush_c_stdio()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text.append(tmp.read().decode("utf-8", "replace"))


def allocation_report(interpreter: Any) -> dict[str, int]:
    """Call ``interpreter.print_allocations()`` with fd 2 captured and parse what it printed."""
    with captured_fd2() as read:
        interpreter.print_allocations()
    return parse_allocations(read())


def make_interpreter(model: bytes, arena_size: int = ARENA_START_BYTES) -> Any:
    """A TFLM host interpreter of ``model``, the arena grown 4x on allocation failure up to :data:`ARENA_MAX_BYTES`."""
    runtime = require("tflite_micro").runtime
    size = arena_size
    while True:
        try:
            # The failure report (the same allocation lines) goes to fd 2; keep it out of the caller's log.
            with captured_fd2() as read:
                return runtime.Interpreter.from_bytes(model, arena_size=size)
        except RuntimeError as exc:
            if size >= ARENA_MAX_BYTES:
                report = read()[-500:]
                raise RuntimeError(f"TFLM could not allocate the model in a {size}-byte arena: {exc}; {report}") \
                    from exc
            size = min(size * 4, ARENA_MAX_BYTES)


def _quantize(x: np.ndarray, details: dict[str, Any]) -> np.ndarray:
    dtype = np.dtype(details["dtype"])
    if dtype == np.float32:
        return x.astype(np.float32)
    q = details["quantization_parameters"]
    scale, zero = float(q["scales"][0]), int(q["zero_points"][0])
    info = np.iinfo(dtype)
    return np.clip(np.round(x / scale) + zero, info.min, info.max).astype(dtype)


def _dequantize(y: np.ndarray, details: dict[str, Any]) -> np.ndarray:
    if np.dtype(details["dtype"]) == np.float32:
        return y.astype(np.float32)
    q = details["quantization_parameters"]
    return ((y.astype(np.float32) - int(q["zero_points"][0])) * float(q["scales"][0])).astype(np.float32)


def run_tflm(model: bytes, inputs: np.ndarray) -> TFLMRun:
    """Run ``model`` in the TFLM host interpreter on each image of ``inputs`` (float32 NCHW in [-1, 1]).

    int8 models get their input quantized with the model's input scale and zero point and
    their logits dequantized. The arena figures are read after the first ``invoke()``.
    """
    x = np.asarray(inputs, dtype=np.float32)
    if x.ndim != 4 or x.shape[0] < 1:
        raise ValueError(f"inputs: expected float32 NCHW (N, 3, S, S), got {x.shape}")
    interpreter = make_interpreter(model)
    in_details = interpreter.get_input_details(0)
    out_details = interpreter.get_output_details(0)
    want = tuple(int(d) for d in in_details["shape"])
    nhwc = np.ascontiguousarray(x.transpose(0, 2, 3, 1))
    if (1, *nhwc.shape[1:]) != want:
        raise ValueError(f"inputs: images of NHWC shape {nhwc.shape[1:]}, the model takes {want}")
    logits, seconds = [], []
    report: dict[str, int] | None = None
    for image in nhwc:
        interpreter.set_input(_quantize(image[None], in_details), 0)
        start = time.perf_counter()
        interpreter.invoke()
        seconds.append(time.perf_counter() - start)
        logits.append(_dequantize(np.array(interpreter.get_output(0)), out_details)[0])
        if report is None:
            report = allocation_report(interpreter)
    assert report is not None
    return TFLMRun(
        arena_bytes=report["total"],
        arena_head_bytes=report["head"],
        arena_tail_bytes=report["tail"],
        flash_bytes=len(model),
        logits=np.stack(logits).transpose(0, 3, 1, 2).copy(),
        seconds_per_invoke=statistics.median(seconds),
        allocations=report,
    )


def measure_file(path: Path, *, invokes: int = 3) -> dict[str, float | int]:
    """Run a ``.tflite`` file in TFLM on ``invokes`` random inputs of its own input shape.

    Returns ``{"latency_s": host seconds per invoke (median), "ram_bytes": arena total,
    "flash_bytes": file size}``: the TFLM host interpreter standing in for a board.
    """
    if invokes < 1:
        raise ValueError(f"invokes: must be at least 1 (got {invokes})")
    model = Path(path).read_bytes()
    details = make_interpreter(model).get_input_details(0)
    _, height, width, channels = (int(d) for d in details["shape"])
    rng = np.random.default_rng(0)
    images = rng.uniform(-1.0, 1.0, size=(invokes, channels, height, width)).astype(np.float32)
    run = run_tflm(model, images)
    return {"latency_s": run.seconds_per_invoke, "ram_bytes": run.arena_bytes, "flash_bytes": run.flash_bytes}
