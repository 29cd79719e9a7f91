"""The state vocabulary: every status a search, run, generation, candidate or final model can have.

This is the only place status values are spelled. The ORM's CHECK constraints, the API's
schemas, the planner's transitions and the worker all use these enums and sets; the
values are the external contract's (CONTRACT §4). Which state may follow which is
:data:`core.transitions.LIFECYCLES`, and :func:`core.transitions.transition` makes every move.

Lifecycles:

- search, run and final model: ``queued → running → succeeded | failed | cancelled``;
- candidate: ``queued → running → succeeded | failed``, or written final as ``rejected``
  (over its run's Flops threshold, never trained) or ``cached`` (an identical genome's
  result reused); under successive halving a ``succeeded`` child that goes on to the next
  rung is ``queued`` again (``candidates.fully_trained`` tells a lower rung's result apart);
- generation: ``open → closed`` (closed once its children are done and A_b is chosen);
- board measurement of a final model's ``.tflite``: ``queued → running → succeeded | failed``;
- a final model's TensorFlow Lite export: written once, ``exported``, ``failed`` or ``unavailable``.
"""

from __future__ import annotations

from enum import StrEnum


class SearchStatus(StrEnum):
    """Where a search, one of its runs, or a run's final training is in its lifecycle."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"

    def is_finished(self) -> bool:
        """A finished search, run or final model never changes again."""
        return self in FINISHED


RunStatus = SearchStatus
"""A run (one Flops multiplier of a search) moves through the same states as its search."""
FinalStatus = SearchStatus
"""A run's final training moves through the same states as a search."""


class CandidateStatus(StrEnum):
    """Where one child of a generation is."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    REJECTED = "rejected"
    CACHED = "cached"


class MeasurementStatus(StrEnum):
    """Where one measurement of a final model on a team's board (``affnas board-agent``) is."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"


class TFLiteStatus(StrEnum):
    """How a final model's TensorFlow Lite export went (``metrics["tflite"]["status"]``)."""

    EXPORTED = "exported"
    """Both files written and measured by TensorFlow Lite Micro."""
    FAILED = "failed"
    """The conversion or its check failed (the error says why); the ONNX model stands."""
    UNAVAILABLE = "unavailable"
    """The worker has no ``affnas[tflite]``."""


class GenerationStatus(StrEnum):
    OPEN = "open"
    CLOSED = "closed"


ACTIVE: tuple[SearchStatus, ...] = (SearchStatus.QUEUED, SearchStatus.RUNNING)
"""A search, run or final model in one of these states may still change."""
FINISHED: tuple[SearchStatus, ...] = (SearchStatus.SUCCEEDED, SearchStatus.FAILED, SearchStatus.CANCELLED)
"""A search, run or final model in one of these states never changes again."""

PENDING: tuple[CandidateStatus, ...] = (CandidateStatus.QUEUED, CandidateStatus.RUNNING)
"""A candidate waiting for a worker, or being trained by one."""
BARRIER_DONE: tuple[CandidateStatus, ...] = (CandidateStatus.SUCCEEDED, CandidateStatus.FAILED, CandidateStatus.CACHED)
"""A slotted child in one of these states counts as done for its generation's barrier."""
RANKED: tuple[CandidateStatus, ...] = (CandidateStatus.SUCCEEDED, CandidateStatus.CACHED)
"""A candidate in one of these states carries a validation result, takes part in selection and may be a run's best."""


def spelled(enum: type[StrEnum]) -> str:
    """The values of ``enum`` as a phrase for documentation: ``queued, running, ... or cancelled``."""
    values = [member.value for member in enum]
    return ", ".join(values[:-1]) + " or " + values[-1]
