"""``/searches/{id}/front``: the front of a pareto search, its non-dominated trained candidates and hypervolume."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response

from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, conflict, error_response, not_found
from server.api.params import SearchId
from server.deps import CurrentTeam, StoreDep
from server.schemas.front import REFERENCE_TEXT, FrontOut
from server.store.front import NoFront

router = APIRouter(prefix="/searches", tags=["searches"], responses=AUTH_RESPONSES)

NO_FRONT_RESPONSE: dict[int | str, dict[str, Any]] = {409: error_response(
    "The search's objective has no front (threshold)", "search 7 has no front: its objective is threshold (error "
    "under each threshold; submit it with objective pareto for one)")}


@router.get("/{search_id}/front", response_model=FrontOut, responses={**NOT_FOUND_RESPONSE, **NO_FRONT_RESPONSE},
            description="The front of a pareto search: the non-dominated candidates of its run trained in full "
            "(each as the candidates list gives it, with its position in the run's selection order and its final "
            "model if it has one), and the front's hypervolume after each generation. " + REFERENCE_TEXT)
def get_front(search_id: SearchId, team: CurrentTeam, store: StoreDep) -> Response:
    try:
        front = store.front(team.id, search_id)
    except NoFront as exc:
        raise conflict(str(exc)) from None
    if front is None:
        raise not_found(f"search {search_id} not found")
    return Response(front.model_dump_json(), media_type="application/json")  # built validated: serialise once
