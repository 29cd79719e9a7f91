"""The files of a run's final model: their kinds, names and media types, and the bytes the store keeps.

A final model's artifacts are small (a tiny network's weights and ONNX file are kilobytes,
the overlay a few tens of kilobytes), so they are kept in the SQL store with the model
(``final_artifacts``): the API serves them on any host, and a worker on another machine
needs only the database, Redis and its copy of the dataset, no shared filesystem.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ArtifactFile:
    name: str
    """File name in the URL ``/searches/{id}/runs/{run_id}/<name>`` and in a worker's output directory."""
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


def sha256_hex(content: bytes) -> str:
    return hashlib.sha256(content).hexdigest()
