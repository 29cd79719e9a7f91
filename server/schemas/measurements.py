"""A final model's ``.tflite`` file measured on a team's board, as the API answers it."""

from __future__ import annotations

from datetime import datetime

from pydantic import Field

from core.artifacts import Precision
from core.states import MeasurementStatus, spelled
from server.schemas.common import FLOPS_TEXT, Out


class BoardMeasurementOut(Out):
    id: int = Field(description="Measurement id")
    run: int = Field(description="Id of the run whose final model was measured")
    precision: Precision = Field(description="Which .tflite of the final model")
    flops: int = Field(description=f"The network's {FLOPS_TEXT}")
    status: MeasurementStatus = Field(description=spelled(MeasurementStatus))
    agent: str | None = Field(description="The board agent that took it")
    latency_s: float | None = Field(description="Latency the board command measured, seconds")
    ram_bytes: int | None = Field(description="RAM the board command measured, bytes")
    flash_bytes: int | None = Field(description="Flash the board command measured, bytes")
    error: str | None = Field(description="Why the measurement failed (exit status, timeout, or output)")
    stderr: str | None = Field(description="The end of the board command's standard error")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")
