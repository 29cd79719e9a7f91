"""``GET /team``: the team the request's API key belongs to (the dashboard's sign-in checks a key with it)."""

from __future__ import annotations

from fastapi import APIRouter

from server.api.errors import AUTH_RESPONSES
from server.deps import CurrentTeam
from server.schemas.teams import TeamOut

router = APIRouter(tags=["team"], responses=AUTH_RESPONSES)


@router.get("/team", response_model=TeamOut)
def current_team(team: CurrentTeam) -> TeamOut:
    """The team whose key authorised this request."""
    return TeamOut(id=team.id, name=team.name)
