"""The files of final models, as the API serves them: by run (its best-ranked final model), or by final model."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import ColumnElement, select

from core.db.models import FinalArtifact, FinalModel, Run, Search
from core.states import FinalStatus
from server.store.common import SessionStore


@dataclass(frozen=True, slots=True)
class FinalFile:
    """One file of a run's final model: the model's status, and the file's bytes from the store.

    ``legacy_path`` is where a final model recorded before the store kept artifacts left the
    file (on the disk of the host that trained it); ``None`` for every newer one.
    """

    status: FinalStatus
    content: bytes | None
    sha256: str | None
    legacy_path: str | None


class ArtifactStore(SessionStore):
    """Final models' files."""

    def final_file(self, team_id: int, search_id: int, run_id: int, kind: str) -> FinalFile | None:
        """File ``kind`` of the final model of the team's run, its best-ranked one when it has several (None when
        there is no such run or no final model)."""
        return self._file(team_id, search_id, kind, Run.id == run_id)

    def final_model_file(self, team_id: int, search_id: int, final_id: int, kind: str) -> FinalFile | None:
        """File ``kind`` of final model ``final_id`` of the team's search (None when there is no such final model)."""
        return self._file(team_id, search_id, kind, FinalModel.id == final_id)

    def _file(self, team_id: int, search_id: int, kind: str, which: ColumnElement[bool]) -> FinalFile | None:
        with self.session_factory() as session:
            row = session.scalars(
                select(FinalModel).join(Run, FinalModel.run_id == Run.id).join(Search, Run.search_id == Search.id)
                .where(which, Search.id == search_id, Search.team_id == team_id).order_by(FinalModel.id).limit(1)
            ).first()
            if row is None:
                return None
            stored = session.execute(
                select(FinalArtifact.content, FinalArtifact.sha256)
                .where(FinalArtifact.final_model_id == row.id, FinalArtifact.kind == kind)
            ).one_or_none()
            legacy = {"onnx": row.onnx_path, "overlay": row.overlay_path, "metrics": row.metrics_path,
                      "weights": row.weights_path}.get(kind)
            return FinalFile(status=row.status, content=stored.content if stored else None,
                             sha256=stored.sha256 if stored else None, legacy_path=legacy)

    def run_exists(self, team_id: int, search_id: int, run_id: int) -> bool:
        with self.session_factory() as session:
            found = session.scalar(
                select(Run.id).join(Search, Run.search_id == Search.id)
                .where(Run.id == run_id, Search.id == search_id, Search.team_id == team_id)
            )
            return found is not None
