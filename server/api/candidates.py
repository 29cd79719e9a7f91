"""``GET /searches/{id}/candidates``: every candidate of a search, filtered, sorted, paginated."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from core.db.models import ID_MAX
from core.states import CandidateStatus
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, invalid, not_found
from server.api.params import Offset, SearchId
from server.deps import CurrentTeam, StoreDep
from server.schemas import CandidatePage
from server.store import SORT_COLUMNS, CandidateQuery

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
