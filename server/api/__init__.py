"""The HTTP API (CONTRACT §4): one router per resource, gathered under ``/api/v1``."""

from __future__ import annotations

from fastapi import APIRouter

from server.api import (
    artifacts,
    candidates,
    datasets,
    devices,
    front,
    health,
    measurements,
    reports,
    searches,
    team,
    worker_datasets,
)
from server.urls import API_PREFIX


def api_router() -> APIRouter:
    router = APIRouter(prefix=API_PREFIX)
    for module in (health, team, datasets, devices, searches, front, candidates, artifacts, measurements, reports,
                   worker_datasets):
        router.include_router(module.router)
    return router
