"""A run's and its search's own transitions: started, failed, and the search settled once every run ended."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Run, Search
from core.db.types import utcnow
from core.simulated import final_skipped
from core.states import ACTIVE, RunStatus, SearchStatus
from core.transitions import transition


def mark_started(session: Session, run_id: int) -> None:
    """The run and its search become ``running`` when a worker claims their first job of either kind."""
    now = utcnow()
    run = session.get_one(Run, run_id)
    if run.status == RunStatus.QUEUED:
        transition(session, run, RunStatus.RUNNING, started_at=now)
    search = session.get_one(Search, run.search_id)
    if search.status == SearchStatus.QUEUED:
        transition(session, search, SearchStatus.RUNNING, started_at=now)


def fail_run(session: Session, search: Search, run: Run, reason: str) -> None:
    """The run cannot go on: ``failed`` with ``reason``; the search settles if it was the last run."""
    transition(session, run, RunStatus.FAILED, error=reason, finished_at=utcnow())
    settle_search(session, search)


def succeed_run(session: Session, search: Search, run: Run) -> None:
    transition(session, run, RunStatus.SUCCEEDED, finished_at=utcnow())
    settle_search(session, search)


def settle_search(session: Session, search: Search) -> None:
    """Once every run has ended: ``succeeded`` if all did, else ``failed`` naming the failed runs.

    The other runs of a search go on when one fails: their thresholds' results still count.
    """
    session.flush()
    runs = session.scalars(select(Run).where(Run.search_id == search.id).order_by(Run.id)).all()
    if search.status not in ACTIVE or any(r.status in ACTIVE for r in runs):
        return
    failed = [r for r in runs if r.status == RunStatus.FAILED]
    if failed:
        transition(session, search, SearchStatus.FAILED, finished_at=utcnow(), status_reason="; ".join(
            f"run {r.id} (multiplier {r.multiplier}): {r.error}" for r in failed))
    else:  # a simulated search's runs may have ended without final trainings: it says so
        reason = final_skipped(session, search)
        values: dict[str, Any] = {"status_reason": reason} if reason else {}
        transition(session, search, SearchStatus.SUCCEEDED, finished_at=utcnow(), **values)
