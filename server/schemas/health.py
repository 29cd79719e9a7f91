"""Body of ``/health``: whether the database and the queue answer."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from server.schemas.common import Out


class HealthOut(Out):
    status: Literal["ok", "degraded"] = Field(description="ok when the database and the queue both answer")
    database: str = Field(description="ok, or the error reaching it")
    queue: str = Field(description="ok, or the error reaching it")
