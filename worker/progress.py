"""How training reports to the job that runs it, and how that job stops it.

Both training loops (:mod:`worker.training`, :mod:`worker.final`) and the trainer interface
(:mod:`worker.trainer`) import these; this module imports none of them, so the three do
not import each other in a circle. Torch-free.
"""

from __future__ import annotations

from collections.abc import Callable

EpochCallback = Callable[[int, float], None]
"""Called after every epoch with (epoch, validation loss)."""
ShouldStop = Callable[[], bool]
"""Asked after every epoch; when it says True, training raises :class:`TrainingCancelled`."""


class TrainingCancelled(Exception):
    """Raised at an epoch end when ``should_stop()`` says the job was withdrawn or lost its row."""
