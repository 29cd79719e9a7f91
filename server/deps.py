"""Request dependencies shared by the routers, as ``Annotated`` aliases.

The app keeps its settings, store and orchestrator on ``app.state`` (see
:func:`server.main.create_app`); these dependencies hand them to routes (``async`` so that
FastAPI does not hop to a worker thread for an attribute lookup).
"""

from __future__ import annotations

from typing import Annotated, Protocol

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from core.planner import NewSearch
from core.settings import Settings
from server.store import Store
from server.store.devices import DeviceStore
from server.store.teams import TeamInfo
from server.store.workers import WorkerTokenInfo

__all__ = ["CurrentTeam", "CurrentWorker", "DeviceStoreDep", "SearchControl", "SearchControlDep", "SettingsDep",
           "StoreDep"]


class SearchControl(Protocol):
    """What the API needs of the planner, its one door (``core.orchestrator.Orchestrator`` is it); start and
    cancel always after the API's own transaction committed."""

    def create_search(self, new: NewSearch) -> int:
        """Record a validated search (``queued``) and one run per multiplier; its id."""
        ...

    def start_search(self, search_id: int) -> None:
        """Spawn generation 1 of every run of a committed ``queued`` search and enqueue its children."""
        ...

    def cancel_search(self, search_id: int) -> None:
        """Mark the search, its runs and its queued rows cancelled and withdraw their jobs."""
        ...

_bearer = HTTPBearer(auto_error=False, description="A team API key: `Authorization: Bearer affnas_...`")
_worker_bearer = HTTPBearer(auto_error=False, scheme_name="WorkerToken",
                            description="A worker token (`affnas worker-token create`): "
                                        "`Authorization: Bearer affnas_wt_...`")


async def get_app_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_store(request: Request) -> Store:
    store: Store = request.app.state.store
    return store


async def get_search_control(request: Request) -> SearchControl:
    control: SearchControl = request.app.state.orchestrator
    return control


SettingsDep = Annotated[Settings, Depends(get_app_settings)]
StoreDep = Annotated[Store, Depends(get_store)]
SearchControlDep = Annotated[SearchControl, Depends(get_search_control)]


async def get_device_store(store: StoreDep) -> DeviceStore:
    return DeviceStore(store.session_factory)


DeviceStoreDep = Annotated[DeviceStore, Depends(get_device_store)]


def _unauthorized(message: str) -> HTTPException:
    return HTTPException(status.HTTP_401_UNAUTHORIZED, detail=message, headers={"WWW-Authenticate": "Bearer"})


def get_current_team(
    store: StoreDep, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> TeamInfo:
    """The team whose live API key is the bearer token; 401 otherwise."""
    if credentials is None or credentials.scheme.lower() != "bearer" or not credentials.credentials:
        raise _unauthorized("missing API key: send Authorization: Bearer <team API key>")
    team = store.team_for_key(credentials.credentials)
    if team is None:
        raise _unauthorized("invalid or revoked API key")
    return team


CurrentTeam = Annotated[TeamInfo, Depends(get_current_team)]


def get_current_worker(
    store: StoreDep, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_worker_bearer)]
) -> WorkerTokenInfo:
    """The live worker token that is the bearer token; 401 otherwise, 403 for a team's API key."""
    if credentials is None or credentials.scheme.lower() != "bearer" or not credentials.credentials:
        raise _unauthorized("missing worker token: send Authorization: Bearer <worker token> "
                            "(`affnas worker-token create` on the API's machine; AFFNAS_WORKER_TOKEN on a worker)")
    worker = store.worker_for_token(credentials.credentials)
    if worker is not None:
        return worker
    if store.team_for_key(credentials.credentials) is not None:
        raise HTTPException(status.HTTP_403_FORBIDDEN,
                            detail="a team key is not a worker token: this route serves workers only "
                                   "(`affnas worker-token create` prints one; give it to workers as "
                                   "AFFNAS_WORKER_TOKEN)")
    raise _unauthorized("invalid or revoked worker token")


CurrentWorker = Annotated[WorkerTokenInfo, Depends(get_current_worker)]
