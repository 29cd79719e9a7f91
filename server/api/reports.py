"""``GET /searches/{id}/report.html``: the search as one self-contained HTML file (:mod:`server.report`)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, not_found
from server.api.params import SearchId
from server.deps import CurrentTeam, StoreDep
from server.report import render_report
from server.schemas.front import FrontOut
from server.store.front import NoFront

router = APIRouter(prefix="/searches", tags=["searches"], responses={**AUTH_RESPONSES, **NOT_FOUND_RESPONSE})


@router.get("/{search_id}/report.html", response_class=HTMLResponse,
            responses={200: {"content": {"text/html": {}}, "description": "The report"}})
def search_report(search_id: SearchId, request: Request, team: CurrentTeam, store: StoreDep) -> HTMLResponse:
    """The search's plots and tables (the dashboard's search page) as one HTML file that opens without a
    network: plotly.js, the scripts and the data (a pareto search's front too) are embedded; its links lead back
    to this server."""
    search = store.get_search(team.id, search_id)
    columns = store.candidate_columns(team.id, search_id)
    if search is None or columns is None:
        raise not_found(f"search {search_id} not found")
    front: FrontOut | None
    try:
        front = store.front(team.id, search_id)
    except NoFront:  # a threshold search: its report has no front, as its page has none
        front = None
    filename = f"affnas-search-{search_id}.html"
    return HTMLResponse(render_report(search, columns, str(request.base_url), front),
                        headers={"Content-Disposition": f'inline; filename="{filename}"'})
