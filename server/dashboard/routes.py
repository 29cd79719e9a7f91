"""The dashboard's routes: page shells and static assets (none of them in the OpenAPI document)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Request
from fastapi.responses import FileResponse, HTMLResponse

from core.db.models import ID_MAX
from server.dashboard.assets import asset_path, media_type
from server.dashboard.pages import SECURITY_HEADERS, render_page
from server.dashboard.vocabulary import submit_fields

PageId = Annotated[int, Path(ge=1, le=ID_MAX)]


def _page(name: str, words: dict[str, Any] | None = None, **ids: int) -> HTMLResponse:
    return HTMLResponse(render_page(name, words, **ids), headers=SECURITY_HEADERS)


def dashboard_router() -> APIRouter:
    router = APIRouter(include_in_schema=False)

    @router.get("/", response_class=HTMLResponse)
    def searches_page(request: Request) -> HTMLResponse:
        # the form's fields are those of the document /openapi.json serves: a field of the request model is one
        return _page("searches", {"submit_fields": submit_fields(request.app.openapi())})

    @router.get("/signin", response_class=HTMLResponse)
    def signin_page() -> HTMLResponse:
        return _page("signin")

    @router.get("/searches/{search_id}", response_class=HTMLResponse)
    def search_page(search_id: PageId) -> HTMLResponse:
        return _page("search", search_id=search_id)

    @router.get("/searches/{search_id}/candidates/{candidate_id}", response_class=HTMLResponse)
    def candidate_page(search_id: PageId, candidate_id: PageId) -> HTMLResponse:
        return _page("candidate", search_id=search_id, candidate_id=candidate_id)

    @router.get("/searches/{search_id}/runs/{run_id}", response_class=HTMLResponse)
    def final_page(search_id: PageId, run_id: PageId) -> HTMLResponse:
        return _page("final", search_id=search_id, run_id=run_id)

    @router.get("/searches/{search_id}/finals/{final_id}", response_class=HTMLResponse)
    def final_model_page(search_id: PageId, final_id: PageId) -> HTMLResponse:
        # one of a run's final models by its own id (a pareto run's front member), drawn by the final page
        return _page("final", search_id=search_id, final_id=final_id)

    @router.get("/static/{name}")
    def static_asset(name: str) -> FileResponse:
        path = asset_path(name)
        if path is None:
            raise HTTPException(404, detail=f"no dashboard asset named {name!r}")
        return FileResponse(path, media_type=media_type(name), headers={"Cache-Control": "no-cache",
                                                                        "X-Content-Type-Options": "nosniff"})

    return router
