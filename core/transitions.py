"""The allowed transitions of every state enum, and the one function that changes a status.

:data:`LIFECYCLES` says, for every table with a status (and for the TensorFlow Lite export,
written once into a final model's metrics), which states a row may be written in and which
states each state may be reached from. :func:`transition` is the only code that changes a
status: one conditional ``UPDATE … SET status = :to WHERE … AND status IN (the sources of
:to)``, which says whether it happened. A row that another transaction moved on first is
left as it is, and the caller sees ``False`` (tests/test_architecture.py checks that no other
code writes a status).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, cast

from sqlalchemy import ColumnElement, CursorResult, Update, update
from sqlalchemy.orm import Session
from sqlalchemy.orm.attributes import set_committed_value

from core.db.models import BoardMeasurement, Candidate, FinalModel, Generation, Run, Search
from core.states import (
    ACTIVE,
    CandidateStatus,
    FinalStatus,
    GenerationStatus,
    MeasurementStatus,
    RunStatus,
    SearchStatus,
    TFLiteStatus,
)


@dataclass(frozen=True)
class Lifecycle:
    """The states of one enum on one kind of row: those a row is created in, and each state's sources."""

    enum: type[StrEnum]
    initial: frozenset[StrEnum]
    sources: Mapping[StrEnum, frozenset[StrEnum]]
    """For each state that may be reached by a transition, the states it may be reached from."""

    def sources_of(self, to: StrEnum) -> frozenset[StrEnum]:
        """The states a row may move to ``to`` from; ``ValueError`` when no transition leads to it."""
        if to not in self.sources:
            raise ValueError(f"no transition leads to {self.enum.__name__}.{to.name}")
        return self.sources[to]


def _lifecycle(enum: type[StrEnum], initial: Iterable[StrEnum], sources: Mapping[StrEnum, Iterable[StrEnum]]
               ) -> Lifecycle:
    return Lifecycle(enum, frozenset(initial), {to: frozenset(froms) for to, froms in sources.items()})


_SEARCH_LIKE: dict[StrEnum, Iterable[StrEnum]] = {
    SearchStatus.RUNNING: [SearchStatus.QUEUED],  # its first job was claimed
    SearchStatus.SUCCEEDED: [SearchStatus.RUNNING],  # every run succeeded
    SearchStatus.FAILED: ACTIVE,  # a run could not go on (a search's: every run ended, one failed)
    SearchStatus.CANCELLED: ACTIVE,  # cancelled by request
}

LIFECYCLES: dict[str, Lifecycle] = {
    "searches": _lifecycle(SearchStatus, [SearchStatus.QUEUED], _SEARCH_LIKE),
    "runs": _lifecycle(RunStatus, [RunStatus.QUEUED], _SEARCH_LIKE),
    "final_models": _lifecycle(FinalStatus, [FinalStatus.QUEUED], {
        FinalStatus.RUNNING: [FinalStatus.QUEUED],  # claimed
        FinalStatus.QUEUED: [FinalStatus.RUNNING],  # its worker died: re-queued under a new job id
        FinalStatus.SUCCEEDED: [FinalStatus.RUNNING],
        FinalStatus.FAILED: ACTIVE,  # its training failed, or its search failed before it was claimed
        FinalStatus.CANCELLED: [FinalStatus.QUEUED],  # its search was cancelled before it was claimed
    }),
    "candidates": _lifecycle(CandidateStatus, [CandidateStatus.QUEUED, CandidateStatus.REJECTED,
                                               CandidateStatus.CACHED], {
        CandidateStatus.RUNNING: [CandidateStatus.QUEUED],  # claimed
        # its worker died (re-queued under a new job id), or, under halving, promoted to the next rung
        CandidateStatus.QUEUED: [CandidateStatus.RUNNING, CandidateStatus.SUCCEEDED],
        CandidateStatus.SUCCEEDED: [CandidateStatus.RUNNING],
        CandidateStatus.FAILED: [CandidateStatus.QUEUED, CandidateStatus.RUNNING],  # queued: its search ended
    }),
    "generations": _lifecycle(GenerationStatus, [GenerationStatus.OPEN, GenerationStatus.CLOSED], {
        GenerationStatus.CLOSED: [GenerationStatus.OPEN],  # its last child is done and A_b chosen
    }),
    "board_measurements": _lifecycle(MeasurementStatus, [MeasurementStatus.QUEUED], {
        MeasurementStatus.RUNNING: [MeasurementStatus.QUEUED],  # a board agent took it
        MeasurementStatus.SUCCEEDED: [MeasurementStatus.RUNNING],
        MeasurementStatus.FAILED: [MeasurementStatus.RUNNING],  # the command failed, or its agent vanished
    }),
    "final_models.metrics.tflite": _lifecycle(TFLiteStatus, TFLiteStatus, {}),  # written once by the worker
}
"""Every status enum's lifecycle, by the table (or JSON field) that holds it."""

Stateful = Search | Run | FinalModel | Candidate | Generation | BoardMeasurement
StatefulModel = (type[Search] | type[Run] | type[FinalModel] | type[Candidate] | type[Generation]
                 | type[BoardMeasurement])


def updated(session: Session, statement: Update) -> int:
    """Execute a conditional UPDATE; the number of rows it changed (0: the condition no longer held)."""
    result = session.execute(statement.execution_options(synchronize_session=False))
    return int(cast(CursorResult[Any], result).rowcount)


def transition(session: Session, target: Stateful | StatefulModel, to: StrEnum, *where: ColumnElement[bool],
               sources: Iterable[StrEnum] | None = None, **values: Any) -> bool:
    """``UPDATE … SET status = :to, **values WHERE *where AND status IN (sources)``; whether a row moved.

    ``target`` is a model (the rows ``where`` selects) or one loaded row (its id is the
    condition, and once it moved the row in the session holds the written values).
    ``sources`` narrows the states moved from; by default, and at most, every allowed
    source of ``to`` (:data:`LIFECYCLES`).
    """
    row: Stateful | None = None if isinstance(target, type) else target
    model: StatefulModel = type(row) if row is not None else cast(StatefulModel, target)
    allowed = LIFECYCLES[model.__tablename__].sources_of(to)
    chosen = allowed if sources is None else frozenset(sources)
    if not chosen <= allowed:
        raise ValueError(f"{model.__tablename__}: {sorted(chosen - allowed)} may not move to {to.value!r}")
    if row is not None:
        where = (*where, model.id == row.id)
    statement = update(model).where(*where, model.status.in_(sorted(chosen))).values(status=to, **values)
    moved = updated(session, statement) > 0
    if moved and row is not None:
        for column, value in {"status": to, **values}.items():
            set_committed_value(row, column, value)
    return moved
