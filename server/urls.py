"""The URLs the API answers at and links to: its prefix, and the files of a run's final models."""

from __future__ import annotations

from core.artifacts import ARTIFACT_FILES, ArtifactFile

API_PREFIX = "/api/v1"

__all__ = ["API_PREFIX", "ARTIFACT_FILES", "ArtifactFile", "artifact_url", "final_artifact_url"]


def artifact_url(search_id: int, run_id: int, kind: str) -> str:
    """The file of a run's final model (its best-ranked one, when it has several)."""
    return f"{API_PREFIX}/searches/{search_id}/runs/{run_id}/{ARTIFACT_FILES[kind].name}"


def final_artifact_url(search_id: int, final_id: int, kind: str) -> str:
    """The file of one final model, whichever run and rank it is of."""
    return f"{API_PREFIX}/searches/{search_id}/finals/{final_id}/{ARTIFACT_FILES[kind].name}"
