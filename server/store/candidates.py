"""A search's candidates as the API reads them: a page, the columns for plotting, one in detail."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import ColumnElement, func, select

from core.db.models import Candidate, DeviceProfileRow, Generation, Run, Search
from core.planner.starts import start_genome
from core.states import CandidateStatus
from server import views
from server.schemas.candidates import CandidateColumns, CandidateDetail, CandidatePage
from server.store.columns import MAX_COLUMN_POINTS, candidate_columns
from server.store.common import SessionStore, device_names, owns

SORT_COLUMNS: dict[str, Any] = {
    "id": Candidate.id,
    "flops": Candidate.flops,
    "params": Candidate.params,
    "predicted_latency_s": Candidate.predicted_latency_s,
    "flash_bytes": Candidate.flash_bytes,
    "peak_ram_bytes": Candidate.peak_ram_bytes,
    "val_loss": Candidate.val_loss,
    "val_miou": Candidate.val_miou,
    "penalty": Candidate.penalty,
    "train_seconds": Candidate.train_seconds,
    "epochs_run": Candidate.epochs_run,
    "generation": Candidate.generation,
    "created_at": Candidate.created_at,
    "finished_at": Candidate.finished_at,
    "val_accuracy.mean": Candidate.val_acc_mean,
    "val_accuracy.background": Candidate.val_acc_background,
    "val_accuracy.grasp": Candidate.val_acc_grasp,
    "val_accuracy.dont_grasp": Candidate.val_acc_dont_grasp,
}
"""Sort keys of ``GET /searches/{id}/candidates`` (``-key`` for descending)."""


@dataclass(frozen=True, slots=True)
class CandidateQuery:
    """Filters, order and page of a candidates listing; ``sort`` is a key of SORT_COLUMNS, maybe ``-``-prefixed."""

    run: int | None = None
    statuses: tuple[CandidateStatus, ...] = ()
    generation: int | None = None
    sort: str = "id"
    limit: int = 50
    offset: int = 0


class CandidateStore(SessionStore):
    """Candidates of a team's searches."""

    def candidate_columns(self, team_id: int, search_id: int,
                          max_points: int = MAX_COLUMN_POINTS) -> CandidateColumns | None:
        """The team's search's candidates as columns, for plotting: every one up to ``max_points``, else a sample
        that keeps the front and each generation's best (:mod:`server.store.columns`)."""
        with self.session_factory() as session:
            if not owns(session, team_id, search_id):
                return None
            return candidate_columns(session, search_id, max_points)

    def candidate_detail(self, team_id: int, search_id: int, candidate_id: int) -> CandidateDetail | None:
        """One candidate of the team's search with its parent, learning curve, network and the device."""
        with self.session_factory() as session:
            row = session.execute(
                select(Candidate, Search, DeviceProfileRow).join(Search, Search.id == Candidate.search_id)
                .join(DeviceProfileRow, DeviceProfileRow.id == Search.device_id)
                .where(Candidate.id == candidate_id, Candidate.search_id == search_id, Search.team_id == team_id)
            ).first()
            if row is None:
                return None
            candidate, search, device = row
            parent_id = candidate.parent_candidate_id or session.scalar(  # older rows: the generation's parent
                select(Generation.parent_candidate_id).where(Generation.id == candidate.generation_id))
            parent = session.get(Candidate, parent_id) if parent_id is not None else None
            start = start_genome(search, session.get_one(Run, candidate.run_id), device.profile())
            return views.candidate_detail(candidate, parent, start, device, device_names(session, [candidate]))

    def list_candidates(self, team_id: int, search_id: int, query: CandidateQuery) -> CandidatePage | None:
        """One page of the search's candidates (None when the team has no such search)."""
        with self.session_factory() as session:
            owned = session.scalar(select(Search.id).where(Search.id == search_id, Search.team_id == team_id))
            if owned is None:
                return None
            where = _candidate_filters(search_id, query)
            # Order and page the narrow ids first, then join the page's wide rows (genome JSON)
            # to them: sorting whole rows would spill the sort to disk on a large search.
            order = _candidate_order(query.sort)
            page_ids = (
                select(Candidate.id).where(*where).order_by(*order).limit(query.limit).offset(query.offset)
            ).subquery()
            rows = session.execute(
                select(*Candidate.__table__.columns).join(page_ids, page_ids.c.id == Candidate.id).order_by(*order)
            ).all()
            names = device_names(session, rows)
            items = [views.candidate_out(row, names) for row in rows]
            if 0 < len(items) < query.limit or (not items and query.offset == 0):
                total = query.offset + len(items)  # a partial page is the last one: no need to count
            else:
                total = session.scalar(select(func.count()).select_from(Candidate).where(*where)) or 0
            return CandidatePage(items=items, total=total, limit=query.limit, offset=query.offset)


def _candidate_filters(search_id: int, query: CandidateQuery) -> list[ColumnElement[bool]]:
    where: list[ColumnElement[bool]] = [Candidate.search_id == search_id]
    if query.run is not None:
        where.append(Candidate.run_id == query.run)
    if query.statuses:
        where.append(Candidate.status.in_(query.statuses))
    if query.generation is not None:
        where.append(Candidate.generation == query.generation)
    return where


def _candidate_order(sort: str) -> Sequence[Any]:
    descending = sort.startswith("-")
    key = sort.removeprefix("-")
    column = SORT_COLUMNS[key]
    primary = column.desc() if descending else column.asc()
    if column.expression.nullable:
        primary = primary.nulls_last()
    return (primary,) if key == "id" else (primary, Candidate.id.asc())
