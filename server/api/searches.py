"""``/searches``: submit, list, read and cancel a team's searches."""

from __future__ import annotations

import logging
from typing import Annotated

from fastapi import APIRouter, Query, status

from core.datasets.catalog import CatalogError, UnknownDatasetError, get_dataset
from server.admission import admission_problems, dataset_snapshot_of
from server.api.errors import (
    AUTH_RESPONSES,
    CONFLICT_RESPONSE,
    NOT_FOUND_RESPONSE,
    TOO_LARGE_RESPONSE,
    conflict,
    invalid,
    invalid_many,
    not_found,
)
from server.api.params import Offset, SearchId
from server.deps import CurrentTeam, DeviceStoreDep, SearchControlDep, SettingsDep, StoreDep
from server.schemas.searches import SearchOut, SearchPage, SearchRequest
from server.submission import new_search

log = logging.getLogger(__name__)
router = APIRouter(prefix="/searches", tags=["searches"], responses=AUTH_RESPONSES)

MAX_PAGE = 500


@router.post("", status_code=status.HTTP_201_CREATED, response_model=SearchOut, responses=TOO_LARGE_RESPONSE)
def submit_search(
    body: SearchRequest, team: CurrentTeam, store: StoreDep, settings: SettingsDep, control: SearchControlDep,
    devices: DeviceStoreDep,
) -> SearchOut:
    """Submit a search (one run per Flops multiplier); answers with the queued search.

    Refused with a 422 naming the cause: an unknown dataset, a device that is neither a
    built-in profile nor one of the team's, no base_flops given for a device whose latency
    model gives no default, a search over the size caps
    (thresholds × children × generations, and thresholds × children), or one whose first
    generation cannot be spawned (fewer distinct mutations of the start genome under a
    threshold, or within the device's memories at the search's precision, than children asked
    for; no network of the space within them).
    """
    try:
        dataset = get_dataset(body.dataset, settings.datasets_dir, team_id=team.id)
    except (UnknownDatasetError, CatalogError) as exc:
        raise invalid(("body", "dataset"), str(exc), body.dataset) from None
    device = devices.resolve(team.id, body.device)
    if device is None:
        raise invalid(("body", "device"), f"unknown device {body.device!r}: neither a built-in profile nor one of "
                      "this team's (see GET /api/v1/devices)", body.device)
    try:
        base_flops = body.base_flops_on(device.profile)
    except ValueError as exc:
        raise invalid(("body", "base_flops"), str(exc).removeprefix("base_flops: ")) from None
    problems = admission_problems(body, settings, base_flops, device.profile)
    if problems:
        raise invalid_many(problems)
    search_id = control.create_search(new_search(team.id, body, dataset, device.profile, body.resolved_space(),
                                                 device_id=device.row_id,
                                                 dataset_snapshot=dataset_snapshot_of(dataset, settings)))
    try:
        control.start_search(search_id)
    except Exception:  # committed and queued: the reconciler starts it, or ends it failed with the reason
        log.exception("search %d was recorded but could not be started now; the reconciler will", search_id)
    search = store.get_search(team.id, search_id)
    if search is None:  # deleted between commit and read: nothing sensible to answer
        raise not_found(f"search {search_id} not found")
    return search


@router.get("", response_model=SearchPage)
def list_searches(
    team: CurrentTeam,
    store: StoreDep,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE, description="Page size")] = 50,
    offset: Offset = 0,
) -> SearchPage:
    """The team's searches, newest first, paginated (runs are in GET /searches/{id})."""
    return store.list_searches(team.id, limit, offset)


@router.get("/{search_id}", response_model=SearchOut, responses=NOT_FOUND_RESPONSE)
def get_search(search_id: SearchId, team: CurrentTeam, store: StoreDep) -> SearchOut:
    """The search with every submitted parameter and its runs: best candidate, counts, final model."""
    search = store.get_search(team.id, search_id)
    if search is None:
        raise not_found(f"search {search_id} not found")
    return search


@router.post(
    "/{search_id}/cancel", response_model=SearchOut,
    responses={**NOT_FOUND_RESPONSE, **CONFLICT_RESPONSE},
)
def cancel_search(search_id: SearchId, team: CurrentTeam, store: StoreDep, control: SearchControlDep) -> SearchOut:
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
