"""The files of a run's final model: their kinds, names and media types, and the bytes the store keeps.

A final model's artifacts are small (a tiny network's weights, ONNX and TFLite files are kilobytes,
the overlay a few tens of kilobytes), so they are kept in the SQL store with the model
(``final_artifacts``): the API serves them on any host, and a worker on another machine
needs only the database, Redis and its copy of the dataset, no shared filesystem.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True, slots=True)
class ArtifactFile:
    name: str
    """File name in the URL ``/searches/{id}/runs/{run_id}/<name>`` and in a worker's output directory."""
    media_type: str
    summary: str
    """One line on the route (it becomes the OpenAPI text)."""
    required: bool = True
    """Whether every final model has it; the TFLite files exist only where the worker has ``affnas[tflite]``."""


ARTIFACT_FILES: dict[str, ArtifactFile] = {
    "onnx": ArtifactFile("model.onnx", "application/octet-stream",
                         "The run's final network in ONNX (float32), for the board's toolchain."),
    "overlay": ArtifactFile("overlay.png", "image/png", "Predicted affordances of the final network over test images "
                            "(PNG)."),
    "metrics": ArtifactFile("metrics.json", "application/json", "Test metrics of the final network (JSON)."),
    "weights": ArtifactFile("weights.pt", "application/octet-stream", "The final network's PyTorch state dict."),
    "tflite": ArtifactFile("model.tflite", "application/octet-stream",
                           "The run's final network in TensorFlow Lite (float32), checked by TensorFlow Lite Micro.",
                           required=False),
    "tflite_int8": ArtifactFile("model_int8.tflite", "application/octet-stream",
                                "The run's final network in TensorFlow Lite, full-integer int8 (input and output "
                                "int8), checked by TensorFlow Lite Micro.", required=False),
}
"""Artifact kind (a key of a run's ``final.artifacts``) → its file."""

REQUIRED_ARTIFACTS: frozenset[str] = frozenset(kind for kind, file in ARTIFACT_FILES.items() if file.required)
"""The kinds every final model has."""
Precision = Literal["fp32", "int8"]
"""A final model's two TFLite files: float32, and full-integer int8."""
TFLITE_ARTIFACTS: dict[str, str] = {"fp32": "tflite", "int8": "tflite_int8"}
"""Precision → the artifact kind of the final model's ``.tflite`` in it."""


def sha256_hex(content: bytes) -> str:
    return hashlib.sha256(content).hexdigest()
