"""Lazy imports of the optional ``tflite`` extra, and the error raised when it is missing."""

from __future__ import annotations

import importlib
import os
from types import ModuleType

EXTRA_HINT = "pip install 'affnas[tflite]'"


class TFLiteUnavailable(RuntimeError):
    """TensorFlow, Keras, LiteRT or the TFLM interpreter is not installed (the ``tflite`` extra)."""


def require(module: str) -> ModuleType:
    """Import ``module`` of the ``tflite`` extra, or raise :class:`TFLiteUnavailable` naming the extra."""
    # TensorFlow's C++ start-up notes (oneDNN, CPU features) go to stderr unless told otherwise.
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise TFLiteUnavailable(
            f"TFLite export needs the optional 'tflite' dependencies ({module} is missing: {exc}); "
            f"install them with: {EXTRA_HINT}"
        ) from exc
