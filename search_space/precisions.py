"""Deployment precisions: the format of the network a team ships, and so the one its memory is judged in.

A search names one :class:`PrecisionKind` of :data:`PRECISIONS` (the first, ``int8``, is the
default; see :mod:`search_space.registry`). Both ``.tflite`` files of a final model are
still exported and measured; the search's precision is the one its children's predicted
arena and file size (and so the ``sram`` and ``flash`` constraints,
:mod:`search_space.constraints`) and its deliverable are of.

:data:`search_space.arena.ArenaPrecision` and :data:`core.artifacts.Precision` spell the
same names as types (tests check that they agree with this registry).
"""

from __future__ import annotations

from dataclasses import dataclass

from search_space.registry import Registry


@dataclass(frozen=True, slots=True)
class PrecisionKind:
    name: str
    description: str
    """What it is, as the API documents it."""


PRECISIONS: Registry[PrecisionKind] = Registry("precision")
INT8 = PRECISIONS.register(PrecisionKind(
    "int8", "full-integer int8 weights and activations (TensorFlow Lite's full-integer quantization)")).name
FP32 = PRECISIONS.register(PrecisionKind("fp32", "float32 weights and activations")).name
