"""``/searches``: submit, list, read and cancel a team's searches."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, status

from core.catalog import CatalogError, UnknownDatasetError, get_dataset
from search_space.devices import get_device
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, conflict, invalid, not_found
from server.deps import CurrentTeam, SearchControlDep, SettingsDep, StoreDep
from server.schemas import Page, SearchOut, SearchRequest, SearchSummary

router = APIRouter(prefix="/searches", tags=["searches"], responses=AUTH_RESPONSES)

MAX_PAGE = 500


@router.post("", status_code=status.HTTP_201_CREATED, response_model=SearchOut)
def submit_search(
    body: SearchRequest, team: CurrentTeam, store: StoreDep, settings: SettingsDep, control: SearchControlDep
) -> SearchOut:
    """Submit a search (one run per Flops multiplier); answers with the queued search."""
    try:
        dataset = get_dataset(body.dataset, settings.datasets_dir)
    except (UnknownDatasetError, CatalogError) as exc:
        raise invalid(("body", "dataset"), str(exc), body.dataset) from None
    search_id = store.create_search(team.id, body, dataset, get_device(body.device), body.resolved_space())
    control.start_search(search_id)
    search = store.get_search(team.id, search_id)
    if search is None:  # deleted between commit and read: nothing sensible to answer
        raise not_found(f"search {search_id} not found")
    return search


@router.get("", response_model=Page[SearchSummary])
def list_searches(
    team: CurrentTeam,
    store: StoreDep,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE, description="Page size")] = 50,
    offset: Annotated[int, Query(ge=0, description="Searches to skip")] = 0,
) -> Page[SearchSummary]:
    """The team's searches, newest first, paginated (runs are in GET /searches/{id})."""
    return store.list_searches(team.id, limit, offset)


@router.get("/{search_id}", response_model=SearchOut, responses=NOT_FOUND_RESPONSE)
def get_search(search_id: int, team: CurrentTeam, store: StoreDep) -> SearchOut:
    """The search with every submitted parameter and its runs: best candidate, counts, final model."""
    search = store.get_search(team.id, search_id)
    if search is None:
        raise not_found(f"search {search_id} not found")
    return search


@router.post(
    "/{search_id}/cancel", response_model=SearchOut,
    responses={**NOT_FOUND_RESPONSE, 409: {"description": "The search has already finished"}},
)
def cancel_search(search_id: int, team: CurrentTeam, store: StoreDep, control: SearchControlDep) -> SearchOut:
    """Stop the search: queued work is withdrawn, running children stop; 409 if already finished."""
    current = store.search_status(team.id, search_id)
    if current is None:
        raise not_found(f"search {search_id} not found")
    if current.is_finished():
        raise conflict(f"search {search_id} has already finished ({current})")
    control.cancel_search(search_id)
    search = store.get_search(team.id, search_id)
    if search is None:
        raise not_found(f"search {search_id} not found")
    return search
