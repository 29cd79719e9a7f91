"""The planner's side of simulated results (:mod:`core.simulated`): a search marked by its first, no final training.

:func:`mark_simulated` runs in the transaction that records a simulated child's result: the
search becomes ``simulated`` (a mixed search, some results real and some simulated, is
simulated: one made-up result is enough to make its ranking meaningless). When a run of a
simulated search has closed its last generation, :func:`skip_final` ends it ``succeeded``
without a final training or an export, and the search, once every run has ended, says why
(:data:`core.simulated.FINAL_SKIPPED`).
"""

from __future__ import annotations

from sqlalchemy import update
from sqlalchemy.orm import Session

from core.db.models import Run, Search
from core.planner.runs import succeed_run
from core.transitions import updated


def mark_simulated(session: Session, search_id: int) -> None:
    """``search_id`` holds a simulated result: it is a simulated search from now on."""
    updated(session, update(Search).where(Search.id == search_id, Search.simulated.is_(False))
            .values(simulated=True))


def skip_final(session: Session, search: Search, run: Run) -> bool:
    """Whether ``run`` (its generations done) ends here without a final training: its search is simulated."""
    session.refresh(search, ["simulated"])
    if not search.simulated:
        return False
    succeed_run(session, search, run)
    return True
