"""``/searches/{id}/runs/{run_id}/<file>``: the files of a run's final model, once it succeeded."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from fastapi import APIRouter, Response
from fastapi.responses import FileResponse

from core.states import FinalStatus
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, not_found
from server.api.params import RunId, SearchId
from server.deps import CurrentTeam, StoreDep
from server.store import Store
from server.urls import ARTIFACT_FILES

router = APIRouter(prefix="/searches", tags=["artifacts"], responses={**AUTH_RESPONSES, **NOT_FOUND_RESPONSE})


def _serve(store: Store, team_id: int, search_id: int, run_id: int, kind: str) -> Response:
    final = store.final_file(team_id, search_id, run_id, kind)
    if final is None:
        if not store.run_exists(team_id, search_id, run_id):
            raise not_found(f"run {run_id} of search {search_id} not found")
        raise not_found(f"run {run_id} has no final model yet")
    if final.status != FinalStatus.SUCCEEDED:
        raise not_found(f"the final model of run {run_id} is not ready (status: {final.status})")
    file = ARTIFACT_FILES[kind]
    if final.content is not None:
        return Response(final.content, media_type=file.media_type, headers={
            "Content-Disposition": f'attachment; filename="{file.name}"', "ETag": f'"{final.sha256}"'})
    if final.legacy_path and Path(final.legacy_path).is_file():  # a model recorded before the store kept files
        return FileResponse(final.legacy_path, media_type=file.media_type, filename=file.name)
    raise not_found(f"the {kind} file of run {run_id} is missing")


def _route(kind: str) -> Callable[..., Response]:
    def serve(search_id: SearchId, run_id: RunId, team: CurrentTeam, store: StoreDep) -> Response:
        return _serve(store, team.id, search_id, run_id, kind)

    return serve


for _kind, _file in ARTIFACT_FILES.items():
    router.add_api_route(
        f"/{{search_id}}/runs/{{run_id}}/{_file.name}", _route(_kind), methods=["GET"], name=f"get_{_kind}",
        response_class=FileResponse, description=_file.summary,
    )
