"""A search's candidates: pages of them (filtered, sorted), all of them as columns, and one in full."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from core.db.models import ID_MAX
from core.states import CandidateStatus
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, invalid, not_found
from server.api.params import CandidateId, Offset, SearchId
from server.deps import CurrentTeam, StoreDep
from server.schemas.candidates import CandidateColumns, CandidateDetail, CandidatePage
from server.store.candidates import SORT_COLUMNS, CandidateQuery

router = APIRouter(prefix="/searches", tags=["candidates"], responses=AUTH_RESPONSES)

MAX_LIMIT = 500
SORT_VALUES = [sign + key for key in SORT_COLUMNS for sign in ("", "-")]
SORT_HELP = (
    "Field to sort by, `-` prefix for descending, ties broken by id; one of: " + ", ".join(SORT_COLUMNS)
    + ". Missing values sort last."
)


@router.get("/{search_id}/candidates", response_model=CandidatePage, responses=NOT_FOUND_RESPONSE)
def list_candidates(
    search_id: SearchId,
    team: CurrentTeam,
    store: StoreDep,
    run: Annotated[int | None, Query(ge=1, le=ID_MAX, description="Only this run's candidates (run id)")] = None,
    status: Annotated[list[CandidateStatus] | None, Query(
        max_length=len(CandidateStatus), description="Only these statuses (repeatable)")] = None,
    generation: Annotated[int | None, Query(ge=0, le=ID_MAX, description="Only this generation (1-based)")] = None,
    sort: Annotated[str, Query(description=SORT_HELP, json_schema_extra={"enum": SORT_VALUES})] = "id",
    limit: Annotated[int, Query(ge=1, le=MAX_LIMIT, description="Page size")] = 50,
    offset: Offset = 0,
) -> Response:
    """The search's candidates, filterable by run, status and generation, sortable, paginated."""
    if sort.removeprefix("-") not in SORT_COLUMNS:
        raise invalid(("query", "sort"), f"unknown sort key {sort!r}; one of: {', '.join(SORT_COLUMNS)}", sort)
    query = CandidateQuery(run=run, statuses=tuple(status or ()), generation=generation, sort=sort,
                           limit=limit, offset=offset)
    page = store.list_candidates(team.id, search_id, query)
    if page is None:
        raise not_found(f"search {search_id} not found")
    # The page is already a validated model: serialise it once, straight to JSON.
    return Response(page.model_dump_json(), media_type="application/json")


@router.get("/{search_id}/columns", response_model=CandidateColumns, responses=NOT_FOUND_RESPONSE)
def candidate_columns(search_id: SearchId, team: CurrentTeam, store: StoreDep) -> Response:
    """Every candidate of the search in one answer, one list per field: what a plot of the whole search needs."""
    columns = store.candidate_columns(team.id, search_id)
    if columns is None:
        raise not_found(f"search {search_id} not found")
    return Response(columns.model_dump_json(), media_type="application/json")


@router.get("/{search_id}/candidates/{candidate_id}", response_model=CandidateDetail, responses=NOT_FOUND_RESPONSE)
def candidate_detail(search_id: SearchId, candidate_id: CandidateId, team: CurrentTeam, store: StoreDep) -> Response:
    """One candidate: its genome resolved into the network it builds, its learning curve, parent and device."""
    detail = store.candidate_detail(team.id, search_id, candidate_id)
    if detail is None:
        raise not_found(f"candidate {candidate_id} of search {search_id} not found")
    return Response(detail.model_dump_json(), media_type="application/json")
