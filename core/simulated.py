"""Simulated results (``AFFNAS_TRAINER=simulated``): how the store keeps them apart from real ones.

A simulated trainer (:mod:`worker.simulated`) sleeps and makes up a child's result; it exists
for benchmarks of the orchestration only. Every result it writes is marked
(``candidates.simulated``), and so is the search it belongs to (``searches.simulated``, set by
the planner with the first one). A search that is not simulated never takes a simulated
result from another search: not as a cached child, not as a point of its performance
predictor, not as a warm start (:func:`reusable_by`).
"""

from __future__ import annotations

from sqlalchemy import ColumnElement, exists, select
from sqlalchemy.orm import Session

from core.db.models import Candidate, FinalModel, Run, Search
from core.states import RunStatus

FINAL_SKIPPED = ("final training skipped: the search's results are simulated (AFFNAS_TRAINER=simulated, for "
                 "benchmarks of the orchestration only), so no network was trained and none is exported")
"""The status reason of a simulated search that ended without final trainings."""


def reusable_by(search: Search) -> tuple[ColumnElement[bool], ...]:
    """The conditions under which another search's candidate result may serve ``search``: any result for a
    simulated search, a real one only for a search that is not."""
    return () if search.simulated else (Candidate.simulated.is_(False),)


def final_skipped(session: Session, search: Search) -> str | None:
    """The status reason of a simulated ``search`` that succeeded: :data:`FINAL_SKIPPED` when a run of it ended
    without a final training; ``None`` otherwise (a real search, or each run's final was trained)."""
    session.refresh(search, ["simulated"])
    if not search.simulated:
        return None
    skipped = session.scalar(select(exists().where(
        Run.search_id == search.id, Run.status == RunStatus.SUCCEEDED, ~exists().where(FinalModel.run_id == Run.id))))
    return FINAL_SKIPPED if skipped else None
