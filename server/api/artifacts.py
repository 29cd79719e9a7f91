"""``/searches/{id}/runs/{run_id}/<file>``: the files of a run's final model, once it succeeded."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, not_found
from server.deps import CurrentTeam, StoreDep

router = APIRouter(prefix="/searches", tags=["artifacts"], responses={**AUTH_RESPONSES, **NOT_FOUND_RESPONSE})


def _serve(store: StoreDep, team_id: int, search_id: int, run_id: int, kind: str, media_type: str) -> FileResponse:
    final = store.final_files(team_id, search_id, run_id)
    if final is None:
        if not store.run_exists(team_id, search_id, run_id):
            raise not_found(f"run {run_id} of search {search_id} not found")
        raise not_found(f"run {run_id} has no final model yet")
    if final.status != "succeeded":
        raise not_found(f"the final model of run {run_id} is not ready (status: {final.status})")
    path = final.paths.get(kind)
    if not path or not Path(path).is_file():
        raise not_found(f"the {kind} file of run {run_id} is missing")
    return FileResponse(path, media_type=media_type, filename=Path(path).name)


@router.get("/{search_id}/runs/{run_id}/model.onnx", response_class=FileResponse)
def get_onnx(search_id: int, run_id: int, team: CurrentTeam, store: StoreDep) -> FileResponse:
    """The run's final network in ONNX (float32), for the board's toolchain."""
    return _serve(store, team.id, search_id, run_id, "onnx", "application/octet-stream")


@router.get("/{search_id}/runs/{run_id}/overlay.png", response_class=FileResponse)
def get_overlay(search_id: int, run_id: int, team: CurrentTeam, store: StoreDep) -> FileResponse:
    """Predicted affordances of the final network over test images (PNG)."""
    return _serve(store, team.id, search_id, run_id, "overlay", "image/png")


@router.get("/{search_id}/runs/{run_id}/metrics.json", response_class=FileResponse)
def get_metrics(search_id: int, run_id: int, team: CurrentTeam, store: StoreDep) -> FileResponse:
    """Test metrics of the final network (JSON)."""
    return _serve(store, team.id, search_id, run_id, "metrics", "application/json")


@router.get("/{search_id}/runs/{run_id}/weights.pt", response_class=FileResponse)
def get_weights(search_id: int, run_id: int, team: CurrentTeam, store: StoreDep) -> FileResponse:
    """The final network's PyTorch state dict."""
    return _serve(store, team.id, search_id, run_id, "weights", "application/octet-stream")
