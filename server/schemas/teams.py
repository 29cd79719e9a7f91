"""Bodies of ``/team``: the team an API key belongs to."""

from __future__ import annotations

from pydantic import Field

from server.schemas.common import Out


class TeamOut(Out):
    id: int = Field(description="Team id")
    name: str = Field(description="Team name")
