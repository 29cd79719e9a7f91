"""``GET /health``: whether the API, the database and the queue are reachable (no key needed)."""

from __future__ import annotations

from collections.abc import Callable

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from core.queueing import get_redis
from server.deps import SettingsDep, StoreDep
from server.schemas.health import HealthOut

router = APIRouter(tags=["health"])


def _check(probe: Callable[[], object]) -> str:
    try:
        probe()
    except Exception as exc:  # any failure to reach a dependency is reported, not raised
        return f"unreachable: {type(exc).__name__}: {exc}"[:300]
    return "ok"


@router.get(
    "/health", response_model=HealthOut, responses={503: {"model": HealthOut, "description": "Something is down"}}
)
def health(store: StoreDep, settings: SettingsDep) -> JSONResponse:
    """Whether the API, its database and its queue answer; 503 names what is down."""
    database = _check(store.ping)
    queue = _check(lambda: get_redis(settings).ping())
    ok = database == "ok" and queue == "ok"
    body = HealthOut(status="ok" if ok else "degraded", database=database, queue=queue)
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)
