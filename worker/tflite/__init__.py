"""TensorFlow Lite export of a trained network and its measurement in TensorFlow Lite Micro.

Needs the optional ``tflite`` extra (``pip install 'affnas[tflite]'``): TensorFlow, Keras 3,
LiteRT and the TFLM host interpreter. Every such import happens inside a function, so that
importing this package costs nothing and a missing extra raises :class:`TFLiteUnavailable`
only when a function is called.

- :mod:`worker.tflite.keras_model`: the PyTorch network rebuilt as a Keras model (NHWC, BN folded).
- :mod:`worker.tflite.convert`: frozen graph → fp32 and full-int8 ``.tflite``, fp32 checked in LiteRT.
- :mod:`worker.tflite.tflm`: running a ``.tflite`` in the TFLM host interpreter and reading its arena.
"""

from __future__ import annotations

from worker.tflite.convert import MAX_ABS_DIFF, TFLiteModels, export_tflite
from worker.tflite.deps import EXTRA_HINT, TFLiteUnavailable
from worker.tflite.tflm import TFLMRun, measure_file, run_tflm

__all__ = [
    "EXTRA_HINT",
    "MAX_ABS_DIFF",
    "TFLMRun",
    "TFLiteModels",
    "TFLiteUnavailable",
    "export_tflite",
    "measure_file",
    "run_tflm",
]
