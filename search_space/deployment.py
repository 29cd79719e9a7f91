"""A final model's deliverable: does the file at the search's precision fit its device, and did the prediction
say so too (pure, no I/O).

A final model has two ``.tflite`` files, fp32 and int8, both measured by TensorFlow Lite Micro
(the arena it allocates, the file's size); the one at the search's precision
(:mod:`search_space.precisions`) is the *deliverable*, the file the team ships. It fits its
device when the measured arena is at most the device's SRAM and the file at most its flash
(:func:`fits_device`): a file that was not measured is not known to fit, whatever was predicted.

The search judged its children by predicted figures at the same precision (the ``sram`` and
``flash`` constraints, :mod:`search_space.constraints`). Where a prediction and the measurement
fall on different sides of the device's limit, :func:`contradictions` says so with both
figures (:attr:`Contradiction.message`)::

    sram: measured 1,108,480-byte int8 arena > 327,680 bytes, predicted 300,000
    flash: measured 900,000-byte fp32 .tflite <= 1,048,576 bytes, predicted 1,100,000
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

from search_space.arena import ArenaPrecision, predicted_arena_bytes
from search_space.constraints import FLASH, SRAM
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.resolve import resolve
from search_space.tflite_size import predicted_tflite_bytes

MEMORY_FIGURES: dict[str, str] = {SRAM: "arena", FLASH: ".tflite"}
"""The constraint judging a memory → what of a file it holds there: the arena in SRAM, the file itself in flash."""


@dataclass(frozen=True, slots=True)
class Contradiction:
    """A measured figure and the predicted one on different sides of the device's limit for it."""

    constraint: str
    """The constraint of the memory (a key of :data:`MEMORY_FIGURES`)."""
    precision: str
    measured_bytes: int
    predicted_bytes: int
    limit_bytes: int

    @property
    def message(self) -> str:
        """``sram: measured 1,108,480-byte int8 arena > 327,680 bytes, predicted 300,000``."""
        side = ">" if self.measured_bytes > self.limit_bytes else "<="
        return (f"{self.constraint}: measured {self.measured_bytes:,}-byte {self.precision} "
                f"{MEMORY_FIGURES[self.constraint]} {side} {self.limit_bytes:,} bytes, "
                f"predicted {self.predicted_bytes:,}")


def fits_device(arena_bytes: int, file_bytes: int, device: DeviceProfile) -> bool:
    """Whether a file whose measured arena and size these are runs on ``device``: arena in SRAM, file in flash."""
    return arena_bytes <= device.sram_bytes and file_bytes <= device.flash_bytes


def contradictions(precision: str, measured_arena_bytes: int, measured_file_bytes: int,
                   predicted_arena_bytes: int | None, predicted_file_bytes: int | None,
                   device: DeviceProfile) -> tuple[Contradiction, ...]:
    """Where the prediction and the measurement of a file at ``precision`` disagree on whether it fits ``device``.

    A figure that was not predicted (``None``) contradicts nothing. SRAM first, then flash.
    """
    pairs = ((SRAM, measured_arena_bytes, predicted_arena_bytes, device.sram_bytes),
             (FLASH, measured_file_bytes, predicted_file_bytes, device.flash_bytes))
    return tuple(Contradiction(constraint, precision, measured, predicted, limit)
                 for constraint, measured, predicted, limit in pairs
                 if predicted is not None and (measured <= limit) != (predicted <= limit))


@dataclass(frozen=True, slots=True)
class Predicted:
    """A network's predicted arena and ``.tflite`` size at one precision."""

    arena_bytes: int
    tflite_bytes: int


def predicted_at(genome: Genome, precision: str, recorded_arena_bytes: int | None = None,
                 recorded_tflite_bytes: int | None = None) -> Predicted:
    """The figures predicted for ``genome`` at ``precision``: those recorded with its candidate where there are,
    else worked out (:func:`search_space.arena.predicted_arena_bytes`,
    :func:`search_space.tflite_size.predicted_tflite_bytes`), as for a candidate recorded before they were."""
    if recorded_arena_bytes is not None and recorded_tflite_bytes is not None:
        return Predicted(arena_bytes=recorded_arena_bytes, tflite_bytes=recorded_tflite_bytes)
    net, at = resolve(genome), cast(ArenaPrecision, precision)
    return Predicted(
        arena_bytes=predicted_arena_bytes(net, at) if recorded_arena_bytes is None else recorded_arena_bytes,
        tflite_bytes=predicted_tflite_bytes(net, at) if recorded_tflite_bytes is None else recorded_tflite_bytes)
