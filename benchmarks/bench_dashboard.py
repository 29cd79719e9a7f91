"""The dashboard's search page with 10,000 candidates: the ``/columns`` answer, and the page in headless Chromium.

What it does:
1. creates a fresh PostgreSQL database (``affnas_test_<pid>_benchdash_<random>``), migrates it
   and claims a Redis database number of its own (as the tests do: ``testkit/services.py``);
2. creates a team and a search with 4 runs (×0.5, ×1, ×2, ×4) and inserts 10,000 candidates
   directly (4 runs × 25 generations × 100 children; the rows of ``testkit/factories.py``:
   real genomes and costs, statuses cycling through succeeded ×2, failed, rejected, cached,
   queued, running), then marks the search and its runs running at generation 25, each run's
   best the succeeded child of highest mean accuracy (what a search half-way through looks like);
3. starts ``affnas serve`` (uvicorn, one process) in a subprocess on a free port;
4. (a) sends ``--requests`` sequential ``GET /api/v1/searches/{id}/columns`` over one keep-alive
   connection (after 3 warm-ups) and times each one client-side (sent → body read and parsed);
   reports the median and maximum, and the answer's size;
5. (b) opens the search page ``--loads`` times in headless Chromium (``/usr/bin/chromium``, or
   ``AFFNAS_CHROMIUM``; viewport 1280 × 900), signed in with the team's key:
   - *cold*: each time in a new browser context (empty HTTP cache, plotly.js parsed afresh);
   - *warm*: each time the same tab navigating to the page again (plotly.js already compiled);
   and measures the time from navigation start to ``body[data-rendered="true"]`` as the page
   itself sees it (``performance.now()`` when a MutationObserver sees the attribute set), with
   the ``/columns`` fetch's duration in it, and counts the scatter's points (traces of
   ``meta.kind == "trained"``, against the API's count of succeeded candidates).

Run: ``.venv/bin/python benchmarks/bench_dashboard.py`` (PostgreSQL on 127.0.0.1:5432, Redis on
127.0.0.1:6379; ``AFFNAS_TEST_PG_ADMIN_URL`` / ``AFFNAS_TEST_REDIS`` to change).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402
from sqlalchemy import func, select, text, update  # noqa: E402

from core.datasets.catalog import BUILTIN  # noqa: E402
from core.db.migrate import upgrade  # noqa: E402
from core.db.models import Candidate, Run, Search  # noqa: E402
from core.db.session import dispose_engines, sessionmaker_for  # noqa: E402
from core.orchestrator import create_search  # noqa: E402
from core.states import CandidateStatus, SearchStatus  # noqa: E402
from search_space.devices import STM32F746G_DISCO  # noqa: E402
from server.schemas.searches import SearchRequest  # noqa: E402
from server.store import Store  # noqa: E402
from server.submission import new_search  # noqa: E402
from testkit import browser as testkit_browser  # noqa: E402
from testkit import services  # noqa: E402
from testkit.factories import add_generation  # noqa: E402
from testkit.livehttp import wait_for  # noqa: E402
from testkit.services import free_port  # noqa: E402

MULTIPLIERS = (0.5, 1.0, 2.0, 4.0)
GENERATIONS = 25
CHILDREN = 100
CHROMIUM = testkit_browser.CHROMIUM
VIEWPORT = {"width": 1280, "height": 900}

RENDERED_AT = """
window.__affnasRenderedAt = null;
new MutationObserver((_, observer) => {
  if (document.body && document.body.dataset.rendered) {
    window.__affnasRenderedAt = [document.body.dataset.rendered, performance.now()];
    observer.disconnect();
  }
}).observe(document, {subtree: true, attributes: true, attributeFilter: ["data-rendered"]});
"""
PAGE_FIGURES = """() => {
  const traces = document.getElementById('scatter').data;
  const points = (kind) => traces.filter((t) => t.meta && t.meta.kind === kind).reduce((n, t) => n + t.x.length, 0);
  const columns = performance.getEntriesByType('resource').find((e) => e.name.endsWith('/columns'));
  const plotly = performance.getEntriesByType('resource').find((e) => e.name.endsWith('/plotly.min.js'));
  const nav = performance.getEntriesByType('navigation')[0];
  return {rendered: window.__affnasRenderedAt, trained: points('trained'), rejected_points: points('rejected'),
          trace_types: [...new Set(traces.map((t) => t.type))],
          columns_fetch_ms: columns ? columns.duration : null, columns_done_ms: columns ? columns.responseEnd : null,
          plotly_loaded_ms: plotly ? plotly.responseEnd : null, dom_content_loaded_ms: nav.domContentLoadedEventEnd};
}"""


def seed(url: str) -> tuple[int, str, int, float]:
    """Team, search, 10,000 candidates; (search id, API key, succeeded candidates, insert seconds)."""
    store = Store(sessionmaker_for(url))
    team, key = store.create_team("bench-dashboard")
    request = SearchRequest(dataset="synthetic", flops_multipliers=list(MULTIPLIERS), generations=GENERATIONS,
                            children=CHILDREN, epochs=5)
    search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    factory = store.session_factory
    started = time.perf_counter()
    with factory() as session:
        run_ids = list(session.scalars(select(Run.id).where(Run.search_id == search_id).order_by(Run.id)))
    for r, run_id in enumerate(run_ids):
        for index in range(1, GENERATIONS + 1):
            add_generation(factory, run_id, index, CHILDREN, seed=r)
    insert_s = time.perf_counter() - started
    with factory.begin() as session:
        now = session.scalar(text("SELECT now()"))
        session.execute(update(Search).where(Search.id == search_id)
                        .values(status=SearchStatus.RUNNING, started_at=now))
        for run_id in run_ids:
            best = session.scalar(select(Candidate.id).where(Candidate.run_id == run_id,
                                                             Candidate.status == CandidateStatus.SUCCEEDED)
                                  .order_by(Candidate.val_acc_mean.desc()).limit(1))
            session.execute(update(Run).where(Run.id == run_id).values(
                status=SearchStatus.RUNNING, generation=GENERATIONS, best_candidate_id=best, started_at=now))
        succeeded = session.scalar(select(func.count()).select_from(Candidate).where(
            Candidate.search_id == search_id, Candidate.status == CandidateStatus.SUCCEEDED))
        session.execute(text("ANALYZE"))
    return search_id, key, int(succeeded or 0), insert_s


@contextmanager
def serving(url: str, redis_url: str) -> Iterator[tuple[str, int]]:
    """``affnas serve`` on ``url`` in a subprocess; (base URL, its pid)."""
    port = free_port()
    env = {**os.environ, "AFFNAS_DATABASE_URL": url, "AFFNAS_REDIS_URL": redis_url,
           "AFFNAS_DATA_DIR": str(ROOT / ".affnas" / "bench-dashboard")}
    server = subprocess.Popen([str(Path(sys.executable).parent / "affnas"), "serve", "--port", str(port)],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        base = f"http://127.0.0.1:{port}"
        wait_for(f"{base}/api/v1/health", timeout_s=30)
        yield base, server.pid
    finally:
        server.terminate()
        server.wait(timeout=20)


def measure_columns(base: str, key: str, search_id: int, n: int) -> dict[str, Any]:
    timings: list[float] = []
    sizes: set[int] = set()
    with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {key}"}, timeout=60) as client:
        for _ in range(3):
            client.get(f"/api/v1/searches/{search_id}/columns").raise_for_status()
        for _ in range(n):
            started = time.perf_counter()
            response = client.get(f"/api/v1/searches/{search_id}/columns")
            body = response.json()
            timings.append((time.perf_counter() - started) * 1000)
            response.raise_for_status()
            sizes.add(len(response.content))
    return {"requests": n, "candidates": len(body["id"]), "median_ms": round(statistics.median(timings), 1),
            "max_ms": round(max(timings), 1), "min_ms": round(min(timings), 1), "bytes": sorted(sizes),
            "content_encoding": response.headers.get("content-encoding", "identity")}


def _load(page: Any, url: str) -> dict[str, Any]:
    started = time.perf_counter()
    page.goto(url)
    page.wait_for_selector('body[data-rendered="true"]', state="attached", timeout=120_000)
    wall_ms = (time.perf_counter() - started) * 1000
    figures: dict[str, Any] = page.evaluate(PAGE_FIGURES)
    figures["wall_ms"] = wall_ms
    return figures


def measure_page(base: str, key: str, search_id: int, loads: int) -> dict[str, list[dict[str, Any]]]:
    from playwright.sync_api import sync_playwright

    url = f"{base}/searches/{search_id}"
    results: dict[str, list[dict[str, Any]]] = {"cold": [], "warm": []}
    errors: list[str] = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True)
        try:
            for _ in range(loads):
                context = browser.new_context(viewport=VIEWPORT)  # type: ignore[arg-type]
                context.add_init_script(f"window.localStorage.setItem('affnas.apiKey', {json.dumps(key)});")
                context.add_init_script(RENDERED_AT)
                page = context.new_page()
                page.on("pageerror", lambda error: errors.append(str(error)))
                results["cold"].append(_load(page, url))
                context.close()
            context = browser.new_context(viewport=VIEWPORT)  # type: ignore[arg-type]
            context.add_init_script(f"window.localStorage.setItem('affnas.apiKey', {json.dumps(key)});")
            context.add_init_script(RENDERED_AT)
            page = context.new_page()
            page.on("pageerror", lambda error: errors.append(str(error)))
            _load(page, url)  # the tab compiles plotly.js once
            for _ in range(loads):
                results["warm"].append(_load(page, url))
            context.close()
        finally:
            browser.close()
    if errors:
        raise RuntimeError(f"the page raised: {errors}")
    return results


def _summary(loads: list[dict[str, Any]], key: str) -> dict[str, float]:
    values = [load[key] for load in loads if load[key] is not None]
    return {"median": round(statistics.median(values)), "max": round(max(values))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--requests", type=int, default=20, help="timed GET /columns requests")
    parser.add_argument("--loads", type=int, default=5, help="page loads per kind (cold, warm)")
    args = parser.parse_args()

    name, url = services.create_database("benchdash")
    try:
        upgrade(url)
        search_id, key, succeeded, insert_s = seed(url)
        with services.claimed_redis_db() as redis_db, serving(url, services.redis_url(redis_db)) as (base, _):
            columns = measure_columns(base, key, search_id, args.requests)
            page = measure_page(base, key, search_id, args.loads)
    finally:
        dispose_engines()
        services.drop_database(name)

    print(f"environment: {platform.platform()}, Python {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}; PostgreSQL on 127.0.0.1; `affnas serve` (uvicorn, 1 process); "
          f"{subprocess.run([CHROMIUM, '--version'], capture_output=True, text=True).stdout.strip()} headless")
    print(f"data: one search, {columns['candidates']} candidates ({len(MULTIPLIERS)} runs × {GENERATIONS} generations "
          f"× {CHILDREN} children; {succeeded} succeeded), inserted directly in {insert_s:.1f} s")
    print(f"(a) GET /api/v1/searches/{{id}}/columns over HTTP, one keep-alive connection, {columns['requests']} "
          f"sequential requests after 3 warm-ups, client-side (sent → JSON parsed): median {columns['median_ms']} ms, "
          f"max {columns['max_ms']} ms, min {columns['min_ms']} ms; answer {columns['bytes'][0]:,} bytes "
          f"({columns['content_encoding']})")
    for kind, loads in page.items():
        rendered = [load["rendered"][1] for load in loads]
        states = {load["rendered"][0] for load in loads}
        trained = {load["trained"] for load in loads}
        print(f"(b) search page, {kind} ({len(loads)} loads): navigation start → body[data-rendered={states}] "
              f"median {statistics.median(rendered):.0f} ms, max {max(rendered):.0f} ms "
              f"(client wall time goto → selector: median {_summary(loads, 'wall_ms')['median']} ms); "
              f"of which plotly.min.js loaded by {_summary(loads, 'plotly_loaded_ms')['median']} ms, "
              f"DOMContentLoaded {_summary(loads, 'dom_content_loaded_ms')['median']} ms, "
              f"/columns fetch {_summary(loads, 'columns_fetch_ms')['median']} ms "
              f"(done at {_summary(loads, 'columns_done_ms')['median']} ms); "
              f"scatter: {sorted(trained)} trained points (API: {succeeded} succeeded), "
              f"{loads[0]['rejected_points']} rejected points, trace types {loads[0]['trace_types']}")
    print(json.dumps({"columns": columns, "page": {kind: [
        {k: (round(v) if isinstance(v, float) else v) for k, v in load.items()} for load in loads]
        for kind, loads in page.items()}}))
    return 0 if all(load["trained"] == succeeded for loads in page.values() for load in loads) else 1


if __name__ == "__main__":
    sys.exit(main())
