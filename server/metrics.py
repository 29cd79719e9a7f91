"""Prometheus metrics of the API process, at ``GET /metrics`` (text format; no API key, like ``/health``).

:func:`install_metrics` gives an app its own :class:`~prometheus_client.CollectorRegistry`
(on ``app.state.metrics_registry``; never the process-global one, so that several apps in
one process, as in the tests, do not collide), the route, and a middleware that times
every request.

What a scrape reports:

- ``affnas_queue_jobs``: jobs waiting in the RQ queue. Left out of a scrape while Redis is
  unreachable, so the other metrics still arrive.
- ``affnas_candidates``, ``affnas_searches``, ``affnas_final_trainings`` (label ``status``,
  every value of its enum in :mod:`core.states`, zeros included so that a series never
  vanishes) and ``affnas_training_seconds`` (the training time of every succeeded
  candidate). They are read from SQL at scrape time, in one grouped query: SQL is the
  state (DESIGN.md), and API processes that kept counts of their own would disagree with
  each other and with the workers. Left out while the database is unreachable.
- ``affnas_http_request_duration_seconds`` (labels ``method``, ``route``, ``status``): the
  route is the path template (``/api/v1/searches/{search_id}``), or ``unmatched``, so a
  client cannot create series by requesting paths; scrapes of ``/metrics`` are not timed.
  This histogram is per process: with ``affnas serve --processes N`` each scrape sees the
  process that answered it.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from fastapi import FastAPI, Request, Response
from fastapi.routing import iter_route_contexts
from prometheus_client import CollectorRegistry, Histogram
from prometheus_client.core import GaugeMetricFamily, Metric
from prometheus_client.exposition import choose_encoder
from prometheus_client.registry import Collector
from redis import Redis
from rq import Queue
from sqlalchemy import (
    ColumnElement,
    CompoundSelect,
    Float,
    Select,
    String,
    cast,
    func,
    literal,
    null,
    select,
    type_coerce,
    union_all,
)
from sqlalchemy.orm import InstrumentedAttribute, Session, sessionmaker
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from core.db.models import Candidate, FinalModel, Search
from core.orchestrator import is_outage
from core.queueing import get_queue, redis_url
from core.settings import Settings
from core.states import CandidateStatus, FinalStatus, SearchStatus

log = logging.getLogger(__name__)

METRICS_PATH = "/metrics"
UNMATCHED_ROUTE = "unmatched"
"""The ``route`` label of a request that matched no route (any unknown path: one series, not one per path)."""
OTHER_METHOD = "other"
"""The ``method`` label of a request whose method is not a standard HTTP one (a client may send any token)."""
HTTP_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS", "TRACE", "CONNECT"})
QUEUE_TIMEOUT_S = 2.0
"""How long a scrape waits for Redis (connect, then answer) before it leaves the queue length out."""


def install_metrics(app: FastAPI) -> None:
    """Serve ``app``'s metrics at ``GET /metrics`` and time its requests; a second call changes nothing.

    Call it while building the app (middleware cannot be added once it serves). Needs
    ``app.state.settings`` and ``app.state.store`` (set by :func:`server.main.create_app`).
    """
    if getattr(app.state, "metrics_registry", None) is not None:
        return  # already installed: a second route and middleware would time every request twice
    registry = CollectorRegistry()
    registry.register(StateCollector(app.state.settings, app.state.store.session_factory))
    latency = Histogram(
        "affnas_http_request_duration_seconds",
        "Time the API took to answer a request, from its arrival to the last byte of the answer (seconds)",
        ("method", "route", "status"), registry=registry,
    )
    app.state.metrics_registry = registry
    app.add_api_route(METRICS_PATH, _metrics, methods=["GET"], include_in_schema=False)
    app.add_middleware(RequestLatency, histogram=latency, routes=RouteTemplates(app))


def _metrics(request: Request) -> Response:
    """The app's registry in the format the scraper asked for (Prometheus text unless it asks for OpenMetrics).

    A plain ``def``: collecting queries the database, so FastAPI runs it in its thread pool.
    """
    encoder, content_type = choose_encoder(request.headers.get("accept", ""))
    return Response(encoder(request.app.state.metrics_registry), media_type=content_type)


# -- the state, read at scrape time ------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _StatusGauge:
    name: str
    help: str
    table: str
    statuses: tuple[StrEnum, ...]
    """Every value of the table's status enum: each gets a sample, zero or not, so no series comes and goes."""


_GAUGES: tuple[_StatusGauge, ...] = (
    _StatusGauge("affnas_candidates", "Candidates (children proposed by every search) per status (rows)",
                 Candidate.__tablename__, tuple(CandidateStatus)),
    _StatusGauge("affnas_searches", "Searches per status (rows)", Search.__tablename__, tuple(SearchStatus)),
    _StatusGauge("affnas_final_trainings", "Final trainings of runs' best architectures per status (rows)",
                 FinalModel.__tablename__, tuple(FinalStatus)),
)


def _state_query() -> CompoundSelect[str, str, int, float | None]:
    """Rows ``(table, status, count, summed train seconds)`` of candidates, searches and final models, per status.

    One statement (a ``UNION ALL`` of three grouped counts), so a scrape is one round trip and
    reads one snapshot. Statuses are read as text: the three tables' enums differ.
    """

    def per_status(
        table: str, status: InstrumentedAttribute[Any], seconds: ColumnElement[float | None]
    ) -> Select[str, str, int, float | None]:
        return select(literal(table, String).label("tab"), type_coerce(status, String).label("status"),
                      func.count().label("n"), seconds).group_by(status)

    candidates = per_status(Candidate.__tablename__, Candidate.status,
                            func.sum(Candidate.train_seconds).label("seconds"))
    searches = per_status(Search.__tablename__, Search.status, cast(null(), Float).label("seconds"))
    finals = per_status(FinalModel.__tablename__, FinalModel.status, cast(null(), Float).label("seconds"))
    return union_all(candidates, searches, finals)


class StateCollector(Collector):
    """The queue length and the database's counts, read when Prometheus scrapes (nothing is kept in memory)."""

    def __init__(self, settings: Settings, session_factory: sessionmaker[Session]) -> None:
        self.settings = settings
        self.session_factory = session_factory
        self._queue: Queue | None = None

    def describe(self) -> Iterable[Metric]:
        """The families without samples: registering checks names without querying anything."""
        yield GaugeMetricFamily("affnas_queue_jobs", _QUEUE_HELP)
        for gauge in _GAUGES:
            yield GaugeMetricFamily(gauge.name, gauge.help, labels=["status"])
        yield GaugeMetricFamily("affnas_training_seconds", _TRAINING_HELP)

    def collect(self) -> Iterable[Metric]:
        yield from self._queue_length()
        yield from self._database_counts()

    def _queue_length(self) -> Iterator[Metric]:
        try:
            waiting = len(self._waiting_queue())
        except Exception as exc:
            if not is_outage(exc):
                raise
            log.warning("metrics: the queue length is left out of this scrape: Redis is unreachable (%s)", exc)
            return
        yield GaugeMetricFamily("affnas_queue_jobs", _QUEUE_HELP, value=waiting)

    def _waiting_queue(self) -> Queue:
        """The search queue on a client of its own whose timeouts keep a scrape from hanging on a lost Redis."""
        if self._queue is None:
            connection = Redis.from_url(redis_url(self.settings), socket_connect_timeout=QUEUE_TIMEOUT_S,
                                        socket_timeout=QUEUE_TIMEOUT_S)
            self._queue = get_queue(self.settings, connection)
        return self._queue

    def _database_counts(self) -> Iterator[Metric]:
        try:
            with self.session_factory() as session:
                rows = session.execute(_state_query()).all()
        except Exception as exc:
            if not is_outage(exc):
                raise
            log.warning("metrics: the database's counts are left out of this scrape: it is unreachable (%s)", exc)
            return
        counts = {(table, status): n for table, status, n, _ in rows}
        for gauge in _GAUGES:
            family = GaugeMetricFamily(gauge.name, gauge.help, labels=["status"])
            for status in gauge.statuses:
                family.add_metric([status.value], counts.get((gauge.table, status.value), 0))
            yield family
        seconds = sum(s or 0.0 for table, status, _, s in rows
                      if table == Candidate.__tablename__ and status == CandidateStatus.SUCCEEDED)
        yield GaugeMetricFamily("affnas_training_seconds", _TRAINING_HELP, value=seconds)


_QUEUE_HELP = "Jobs waiting in the RQ queue for a worker (jobs)"
_TRAINING_HELP = "Training time of every succeeded candidate, summed (seconds)"


# -- request latency ---------------------------------------------------------------------------
class RouteTemplates:
    """Finds the path template of the route a request goes to, as the router would choose it.

    A method the route does not take still counts as that route (the router answers it, with a
    405). The table is built at the first request, once every route (``/metrics`` too) is in.
    """

    def __init__(self, app: FastAPI) -> None:
        self.app = app
        self._routes: list[tuple[re.Pattern[str], frozenset[str], str]] | None = None

    def _table(self) -> list[tuple[re.Pattern[str], frozenset[str], str]]:
        if self._routes is None:
            routes = []
            for context in iter_route_contexts(self.app.routes):
                pattern, template = getattr(context, "path_regex", None), context.path_format
                if isinstance(pattern, re.Pattern) and template:
                    routes.append((pattern, frozenset(context.methods or ()), template))
            self._routes = routes
        return self._routes

    def template(self, scope: Scope) -> str:
        path: str = scope["path"]
        root_path: str = scope.get("root_path", "")
        if root_path and path.startswith(root_path):
            path = path[len(root_path):]
        method = scope.get("method", "")
        partial = None
        for pattern, methods, template in self._table():
            if pattern.match(path):
                if not methods or method in methods:
                    return template
                partial = partial or template
        return partial or UNMATCHED_ROUTE


class RequestLatency:
    """ASGI middleware: observes each request's duration in ``histogram`` by method, route template and status."""

    def __init__(self, app: ASGIApp, histogram: Histogram, routes: RouteTemplates) -> None:
        self.app = app
        self.histogram = histogram
        self.routes = routes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        route = self.routes.template(scope)
        if route == METRICS_PATH:
            await self.app(scope, receive, send)
            return
        status: int | None = None

        async def watching_send(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        started = time.perf_counter()
        try:
            await self.app(scope, receive, watching_send)
        except Exception as exc:
            # Not answered yet: the app's handler of unexpected errors (outside this middleware, see
            # server.api.errors) answers it, 503 for an outage and 500 otherwise.
            if status is None:
                status = 503 if is_outage(exc) else 500
            raise
        finally:
            method = scope["method"] if scope["method"] in HTTP_METHODS else OTHER_METHOD
            self.histogram.labels(method, route, str(status or 500)).observe(time.perf_counter() - started)
