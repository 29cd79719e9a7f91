"""The tables of what follows a run's search: its final model, the final model's files, their board measurements.

Part of the SQL schema of :mod:`core.db.models` (which imports them, so one metadata holds every table).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import BigInteger, Float, ForeignKey, Integer, LargeBinary, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from core.db.base import Base, status_check
from core.db.types import StatusType, utcnow
from core.states import FinalStatus, MeasurementStatus


class FinalModel(Base):
    """The final training of one of a run's architectures: its test metrics; its files are :class:`FinalArtifact` rows.

    A threshold run has one, of its best candidate A*; a pareto run up to ``final_front``, one per chosen member of
    its front (inserted best-ranked first, so the lowest id is the run's best-ranked finalist). Its job's target is
    its own id (``affnas-final-<id>-a<attempt>``, since migration 0012).

    The ``*_path`` columns are the files of final models recorded before the store kept
    artifacts (migration 0005), on the disk of the host that trained them; new rows leave them empty.
    """

    __tablename__ = "final_models"
    __table_args__ = (status_check(FinalStatus), UniqueConstraint("run_id", "candidate_id"))

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    candidate_id: Mapped[int] = mapped_column(ForeignKey("candidates.id"))
    status: Mapped[FinalStatus] = mapped_column(StatusType(FinalStatus), default=FinalStatus.QUEUED)
    job_id: Mapped[str | None] = mapped_column(Text, default=None)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    metrics: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    weights_path: Mapped[str | None] = mapped_column(Text, default=None)
    onnx_path: Mapped[str | None] = mapped_column(Text, default=None)
    metrics_path: Mapped[str | None] = mapped_column(Text, default=None)
    overlay_path: Mapped[str | None] = mapped_column(Text, default=None)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    worker: Mapped[str | None] = mapped_column(Text, default=None)
    progress_epoch: Mapped[int | None] = mapped_column(Integer, default=None)
    progress_loss: Mapped[float | None] = mapped_column(Float, default=None)
    heartbeat_at: Mapped[datetime | None] = mapped_column(default=None)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class FinalArtifact(Base):
    """One file of a final model, its bytes kept in the store (:mod:`core.artifacts`)."""

    __tablename__ = "final_artifacts"
    __table_args__ = (UniqueConstraint("final_model_id", "kind"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    final_model_id: Mapped[int] = mapped_column(ForeignKey("final_models.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(32))
    """A key of :data:`core.artifacts.ARTIFACT_FILES`."""
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    sha256: Mapped[str] = mapped_column(String(64))
    content: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class BoardMeasurement(Base):
    """One measurement of a final model's ``.tflite`` (fp32 or int8) on a team's board, by ``affnas board-agent``.

    Queued when the final model succeeds in a search with ``measure_on_board``; a board agent
    claims it (``job_id``), runs the team's command on the file and records what the command
    printed, or why it failed (its exit status, timeout or output, and its stderr's tail).
    """

    __tablename__ = "board_measurements"
    __table_args__ = (
        status_check(MeasurementStatus),
        UniqueConstraint("final_model_id", "precision"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    final_model_id: Mapped[int] = mapped_column(ForeignKey("final_models.id", ondelete="CASCADE"), index=True)
    search_id: Mapped[int] = mapped_column(ForeignKey("searches.id", ondelete="CASCADE"), index=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    precision: Mapped[str] = mapped_column(String(8))
    """``fp32`` or ``int8``: which ``.tflite`` of the final model (artifact ``tflite`` or ``tflite_int8``)."""
    flops: Mapped[int] = mapped_column(BigInteger)
    """The measured network's Flops (CONTRACT §2), the x of a recalibration's ``(flops, latency_s)`` point."""
    status: Mapped[MeasurementStatus] = mapped_column(StatusType(MeasurementStatus), default=MeasurementStatus.QUEUED)
    job_id: Mapped[str | None] = mapped_column(Text, default=None)
    agent: Mapped[str | None] = mapped_column(Text, default=None)
    """The name of the board agent that claimed it."""
    latency_s: Mapped[float | None] = mapped_column(Float, default=None)
    ram_bytes: Mapped[int | None] = mapped_column(BigInteger, default=None)
    flash_bytes: Mapped[int | None] = mapped_column(BigInteger, default=None)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    stderr: Mapped[str | None] = mapped_column(Text, default=None)
    """The tail of the command's standard error (kept for failed and succeeded measurements)."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)
