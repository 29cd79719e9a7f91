"""How training reports to the job that runs it, and how that job stops it.

Both training loops (:mod:`worker.training`, :mod:`worker.final`) and the trainer interface
(:mod:`worker.trainer`) import these; this module imports none of them, so the three do
not import each other in a circle. Torch-free.
"""

from __future__ import annotations

from collections.abc import Callable

EpochCallback = Callable[[int, float, float | None], None]
"""Called after every epoch with (epoch, validation loss, mean validation accuracy or ``None`` where undefined)."""
ShouldStop = Callable[[], bool]
"""Asked after every epoch; when it says True, training raises :class:`TrainingCancelled`."""
ShouldPrune = Callable[[], str | None]
"""Asked after every epoch of a child's training: why to stop there and keep the result of the epochs trained so far
(learning-curve pruning), or ``None`` to go on."""


class TrainingCancelled(Exception):
    """Raised at an epoch end when ``should_stop()`` says the job was withdrawn or lost its row."""
