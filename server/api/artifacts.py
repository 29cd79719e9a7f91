"""``/searches/{id}/runs/{run_id}/<file>``: the files of a run's final model (its best-ranked, when a pareto run has
several), once it succeeded; ``/searches/{id}/finals/{final_id}/<file>``: those of any one final model."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from fastapi import APIRouter, Response
from fastapi.responses import FileResponse

from core.states import FinalStatus
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, not_found
from server.api.params import FinalId, RunId, SearchId
from server.deps import CurrentTeam, StoreDep
from server.store import Store
from server.store.artifacts import FinalFile
from server.urls import ARTIFACT_FILES

router = APIRouter(prefix="/searches", tags=["artifacts"], responses={**AUTH_RESPONSES, **NOT_FOUND_RESPONSE})


def _serve(store: Store, team_id: int, search_id: int, run_id: int, kind: str) -> Response:
    final = store.final_file(team_id, search_id, run_id, kind)
    if final is None:
        if not store.run_exists(team_id, search_id, run_id):
            raise not_found(f"run {run_id} of search {search_id} not found")
        raise not_found(f"run {run_id} has no final model yet")
    return _answer(final, kind, f"run {run_id}", f"the final model of run {run_id}")


def _serve_final(store: Store, team_id: int, search_id: int, final_id: int, kind: str) -> Response:
    final = store.final_model_file(team_id, search_id, final_id, kind)
    if final is None:
        raise not_found(f"final model {final_id} of search {search_id} not found")
    return _answer(final, kind, f"final model {final_id}", f"final model {final_id}")


def _answer(final: FinalFile, kind: str, of: str, model: str) -> Response:
    if final.status != FinalStatus.SUCCEEDED:
        raise not_found(f"{model} is not ready (status: {final.status})")
    file = ARTIFACT_FILES[kind]
    if final.content is not None:
        return Response(final.content, media_type=file.media_type, headers={
            "Content-Disposition": f'attachment; filename="{file.name}"', "ETag": f'"{final.sha256}"'})
    if final.legacy_path and Path(final.legacy_path).is_file():  # a model recorded before the store kept files
        return FileResponse(final.legacy_path, media_type=file.media_type, filename=file.name)
    raise not_found(f"the {kind} file of {of} is missing")


def _route(kind: str) -> Callable[..., Response]:
    def serve(search_id: SearchId, run_id: RunId, team: CurrentTeam, store: StoreDep) -> Response:
        return _serve(store, team.id, search_id, run_id, kind)

    return serve


def _final_route(kind: str) -> Callable[..., Response]:
    def serve(search_id: SearchId, final_id: FinalId, team: CurrentTeam, store: StoreDep) -> Response:
        return _serve_final(store, team.id, search_id, final_id, kind)

    return serve


for _kind, _file in ARTIFACT_FILES.items():
    router.add_api_route(
        f"/{{search_id}}/runs/{{run_id}}/{_file.name}", _route(_kind), methods=["GET"], name=f"get_{_kind}",
        response_class=FileResponse, description=_file.summary,
    )
    router.add_api_route(
        f"/{{search_id}}/finals/{{final_id}}/{_file.name}", _final_route(_kind), methods=["GET"],
        name=f"get_final_{_kind}", response_class=FileResponse, description=f"{_file.summary} (of one final model)",
    )
