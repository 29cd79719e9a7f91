"""GET latency against a real ``affnas serve`` with many candidate rows in PostgreSQL, and what the queries cost.

The store is loaded by :func:`benchmarks.scale_rows.load_candidates` (one big search holding
``big_share`` of the rows, the rest spread over the other searches), then each route is asked
``requests`` times in turn over one keep-alive connection (after two warm-up requests each), timed
client-side from send to body read: a candidates page as the dashboard's runs table asks for it
(succeeded only, best accuracy first, 50 a page) at offset 0 and deep in the big search, the
search itself, and the scatter plot's data (``GET /searches/{id}/columns``). Then ``EXPLAIN
ANALYZE`` of the page's queries, the search's summary and the columns query, and reconciler passes
over that store.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import httpx
from redis import Redis
from rq import Queue
from sqlalchemy import func, select
from sqlalchemy.dialects import postgresql

from benchmarks.scale_common import connect, summary_ms
from benchmarks.scale_rows import load_candidates
from core.db.models import Candidate
from core.db.session import dispose_engines, sessionmaker_for
from core.orchestrator import Orchestrator
from core.queueing import JobQueue
from core.reconciler import Reconciler
from core.states import CandidateStatus
from server.store.candidates import CandidateQuery, _candidate_filters, _candidate_order
from server.store.columns import columns_query
from server.store.searches import tallies_query
from testkit.stack import open_stack

SORT = "-val_accuracy.mean"
PAGE: dict[str, Any] = {"status": str(CandidateStatus.SUCCEEDED), "sort": SORT, "limit": 50}


def _routes(big: int, typical: int, deep_offset: int) -> dict[str, tuple[str, dict[str, Any]]]:
    return {
        "page_first_big": (f"/searches/{big}/candidates", PAGE),
        "page_deep_big": (f"/searches/{big}/candidates", {**PAGE, "offset": deep_offset}),
        "page_first_typical": (f"/searches/{typical}/candidates", PAGE),
        "search_big": (f"/searches/{big}", {}),
        "search_typical": (f"/searches/{typical}", {}),
        "columns_big": (f"/searches/{big}/columns", {}),
        "columns_typical": (f"/searches/{typical}/columns", {}),
    }


def _time_routes(client: httpx.Client, routes: dict[str, tuple[str, dict[str, Any]]],
                 requests: int) -> dict[str, Any]:
    timings: dict[str, list[float]] = {name: [] for name in routes}
    sizes: dict[str, int] = {}
    for path, params in routes.values():
        for _ in range(2):
            client.get(path, params=params).raise_for_status()
    for _ in range(requests):
        for name, (path, params) in routes.items():
            t = time.perf_counter()
            response = client.get(path, params=params)
            body = response.content
            timings[name].append(time.perf_counter() - t)
            response.raise_for_status()
            sizes[name] = len(body)
    return {name: {**summary_ms(values), "body_bytes": sizes[name]} for name, values in timings.items()}


def _explain(database_url: str, search_id: int, offset: int, total: int) -> dict[str, list[str]]:
    """``EXPLAIN (ANALYZE, BUFFERS)`` of the page's ids (deep and first) and count queries, the search's summary and
    the columns (of a search of ``total`` candidates), as the store builds them."""
    query = CandidateQuery(statuses=(CandidateStatus.SUCCEEDED,), sort=SORT, limit=50, offset=offset)
    where = _candidate_filters(search_id, query)
    statements = {
        "page_ids": select(Candidate.id).where(*where).order_by(*_candidate_order(query.sort)).limit(50).offset(offset),
        "page_count": select(func.count()).select_from(Candidate).where(*where),
        "page_ids_first": select(Candidate.id).where(*where).order_by(*_candidate_order(query.sort)).limit(50),
        "search_summary": tallies_query([search_id]),
        "columns": columns_query(search_id, total),
    }
    plans = {}
    with connect(database_url) as conn:
        for name, statement in statements.items():
            sql = str(statement.compile(dialect=postgresql.dialect(), compile_kwargs={"literal_binds": True})).replace(
                "%%", "%")
            plans[name] = [row[0] for row in conn.execute(f"EXPLAIN (ANALYZE, BUFFERS) {sql}").fetchall()]
    return plans


def _reconciler_passes(database_url: str, redis_url: str, passes: int) -> dict[str, Any]:
    orchestrator = Orchestrator(sessionmaker_for(database_url),
                                JobQueue(Queue("affnas-scale-reads", connection=Redis.from_url(redis_url))))
    reconciler = Reconciler(orchestrator, 3600.0)
    seconds = []
    for _ in range(passes):
        t = time.perf_counter()
        reconciler.run_once()
        seconds.append(time.perf_counter() - t)
    return summary_ms(seconds)


def reads(tmp: Path, rows: int, searches: int, big_share: float, requests: int, passes: int = 5) -> dict[str, Any]:
    """Load ``rows`` candidates over ``searches`` searches, then time the GETs (see the module)."""
    with open_stack(tmp / "reads") as stack:
        with connect(stack.database_url) as conn:
            team_id = conn.execute("SELECT id FROM teams WHERE name = 'e2e'").fetchone()[0]  # type: ignore[index]
        load = load_candidates(stack.database_url, team_id, rows, searches, big_share)
        ids = load.pop("search_ids")
        big, typical = ids[0], ids[len(ids) // 2]
        with connect(stack.database_url) as conn:
            succeeded = conn.execute("SELECT count(*) FROM candidates WHERE search_id = %s AND status = 'succeeded'",
                                     (big,)).fetchone()[0]  # type: ignore[index]
        deep = max(0, (int(succeeded * 0.9) // 50) * 50)
        with stack.client as client:
            timings = _time_routes(client, _routes(big, typical, deep), requests)
        plans = _explain(stack.database_url, big, deep, load["rows_per_search"]["big"])
        reconciler = _reconciler_passes(stack.database_url, stack.redis_url, passes)
        dispose_engines()
    return {"load": load, "big_search_succeeded": succeeded, "deep_offset": deep, "page": PAGE,
            "requests_per_route": requests, "routes": timings, "explain": plans, "reconciler_pass": reconciler}
