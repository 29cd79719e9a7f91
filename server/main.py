"""The FastAPI application: :func:`create_app` wires settings, the store and the orchestrator.

Serve it with ``affnas serve`` (``uvicorn server.main:create_app --factory``). The server
process never imports torch: Flops and latency come from :mod:`search_space`.
"""

from __future__ import annotations

import copy
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from functools import partial
from typing import Any

from fastapi import FastAPI

from core.datasets.catalog import CatalogError, list_datasets
from core.db.session import session_factory_for
from core.orchestrator import Orchestrator, build_orchestrator
from core.settings import Settings, get_settings
from server.api import api_router
from server.api.datasets import UPLOAD_PATH
from server.api.errors import install_error_handlers
from server.dashboard import dashboard_router
from server.dashboard.assets import plotly_js_path
from server.deps import SearchControl
from server.limits import BodyLimit
from server.metrics import install_metrics
from server.store import Store
from server.uploads import FORM_OVERHEAD_BYTES
from server.urls import API_PREFIX

API_DESCRIPTION = (
    "Hardware-aware neural architecture search for tiny affordance-segmentation networks on "
    "microcontrollers. Every call but GET /api/v1/health needs `Authorization: Bearer <team API key>`."
)


@asynccontextmanager
async def _lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Runs the reconciler in the background while the API serves (when the app was built with one)."""
    thread = app.state.reconciler
    if thread is not None:
        thread.start()
    try:
        yield
    finally:
        if thread is not None:
            thread.stop()


def _openapi_with_the_catalog(app: FastAPI, settings: Settings) -> dict[str, Any]:
    """The OpenAPI document, with the public names a search's ``dataset`` may take as they are now in the catalog.

    The document is the same for every team (it needs no key), so a team's uploaded
    datasets are not among them: their names are for that team's eyes only.
    """
    document = copy.deepcopy(FastAPI.openapi(app))  # FastAPI builds it once and keeps it
    try:
        names = [spec.name for spec in list_datasets(settings.datasets_dir)]  # public ones only
    except CatalogError:
        return document  # a broken manifest is reported by GET /datasets, not here
    document["components"]["schemas"]["SearchRequest"]["properties"]["dataset"]["enum"] = names
    return document


def create_app(
    settings: Settings | None = None, orchestrator: SearchControl | None = None, reconcile: bool | None = None
) -> FastAPI:
    """The API app on ``settings`` (default: from the environment) and ``orchestrator`` (default: the real one).

    ``reconcile`` (default: when the real orchestrator is used) runs the reconciler in a
    background thread of the API process, which re-enqueues work whose job vanished; it
    needs a real :class:`~core.orchestrator.Orchestrator`.
    """
    settings = settings or get_settings()
    app = FastAPI(title="affnas", version="0.1.0", description=API_DESCRIPTION, lifespan=_lifespan)
    app.state.settings = settings
    app.state.store = Store(session_factory_for(settings))
    control = orchestrator if orchestrator is not None else build_orchestrator(settings)
    app.state.orchestrator = control
    app.state.reconciler = None
    if reconcile if reconcile is not None else orchestrator is None:
        if not isinstance(control, Orchestrator):
            raise TypeError(f"reconcile needs a core.orchestrator.Orchestrator (got {type(control).__name__})")
        from core.reconciler import reconciler_for

        app.state.reconciler = reconciler_for(settings, control)
    app.include_router(api_router())
    plotly_js_path()  # the dashboard's charts need it: a server without it fails here, not in a browser
    app.include_router(dashboard_router())
    app.openapi = partial(_openapi_with_the_catalog, app, settings)  # type: ignore[method-assign]
    install_error_handlers(app)
    upload_cap = (settings.max_upload_bytes + FORM_OVERHEAD_BYTES,
                  f"AFFNAS_MAX_UPLOAD_BYTES, and {FORM_OVERHEAD_BYTES} for the form around the archive")
    app.add_middleware(BodyLimit, max_bytes=settings.max_request_bytes,
                       routes={("POST", f"{API_PREFIX}{UPLOAD_PATH}"): upload_cap})
    install_metrics(app)  # last, so that its timing wraps every answer (413s included)
    return app
