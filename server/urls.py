"""The URLs the API answers at and links to: its prefix, and the files of a run's final model."""

from __future__ import annotations

from dataclasses import dataclass

API_PREFIX = "/api/v1"


@dataclass(frozen=True, slots=True)
class ArtifactFile:
    name: str
    """File name in the URL ``/searches/{id}/runs/{run_id}/<name>``."""
    media_type: str
    summary: str
    """One line on the route (it becomes the OpenAPI text)."""


ARTIFACT_FILES: dict[str, ArtifactFile] = {
    "onnx": ArtifactFile("model.onnx", "application/octet-stream",
                         "The run's final network in ONNX (float32), for the board's toolchain."),
    "overlay": ArtifactFile("overlay.png", "image/png", "Predicted affordances of the final network over test images "
                            "(PNG)."),
    "metrics": ArtifactFile("metrics.json", "application/json", "Test metrics of the final network (JSON)."),
    "weights": ArtifactFile("weights.pt", "application/octet-stream", "The final network's PyTorch state dict."),
}
"""Artifact kind (a key of a run's ``final.artifacts``) → its file."""


def artifact_url(search_id: int, run_id: int, kind: str) -> str:
    return f"{API_PREFIX}/searches/{search_id}/runs/{run_id}/{ARTIFACT_FILES[kind].name}"
