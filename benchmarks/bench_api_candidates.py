"""Latency of ``GET /api/v1/searches/{id}/candidates?limit=100`` with 10,000 candidates in PostgreSQL.

What it does:
1. creates a fresh PostgreSQL database (``affnas_test_<pid>_bench_<random>``) and migrates it,
   and claims a Redis database number of its own (as the tests do: ``testkit/services.py``);
2. creates a team and a search with 4 runs, and bulk-inserts 10,000 candidates
   (4 runs × 25 generations × 100 children, real genomes and costs, mixed statuses);
3. starts ``affnas serve`` (uvicorn) in a subprocess on a free port;
4. sends ``--requests`` sequential requests over one keep-alive HTTP connection, cycling
   through sorts, offsets and filters, each asking for a page of 100, and times each one
   client-side (request sent → body read and parsed);
5. prints p50/p95/p99 and drops the database.

Run: ``.venv/bin/python benchmarks/bench_api_candidates.py`` (PostgreSQL on 127.0.0.1:5432,
Redis on 127.0.0.1:6379; ``AFFNAS_TEST_PG_ADMIN_URL`` / ``AFFNAS_TEST_REDIS`` to change).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402
from sqlalchemy import insert, text  # noqa: E402

from core.datasets.catalog import BUILTIN  # noqa: E402
from core.db.migrate import upgrade  # noqa: E402
from core.db.models import Candidate, Generation  # noqa: E402
from core.db.session import dispose_engines, sessionmaker_for  # noqa: E402
from core.orchestrator import create_search  # noqa: E402
from core.states import RANKED, CandidateStatus, GenerationStatus  # noqa: E402
from search_space.cost import genome_cost  # noqa: E402
from search_space.devices import STM32F746G_DISCO  # noqa: E402
from search_space.space import random_genome  # noqa: E402
from server.schemas.searches import SearchRequest  # noqa: E402
from server.store import Store  # noqa: E402
from server.submission import new_search  # noqa: E402
from testkit import services  # noqa: E402
from testkit.services import free_port  # noqa: E402

RUNS = (0.5, 1.0, 2.0, 4.0)
GENERATIONS_PER_RUN = 25
CHILDREN = 100
STATUSES = (CandidateStatus.SUCCEEDED,) * 3 + (CandidateStatus.REJECTED, CandidateStatus.CACHED, CandidateStatus.FAILED)
SORTS = ("id", "-flops", "penalty", "-val_accuracy.mean", "train_seconds", "-created_at", "params", "val_loss")
OFFSETS = (0, 100, 2500, 5000, 9900)
PAGE = 100


def _candidate_rows(search_id: int, run_id: int, generation_id: int, index: int, rng: random.Random,
                    genomes: list[Any]) -> list[dict[str, Any]]:
    rows = []
    for slot in range(CHILDREN):
        genome, cost = rng.choice(genomes)
        status = rng.choice(STATUSES)
        trained = status in RANKED
        accs = [rng.random() for _ in range(3)]
        rows.append({
            "search_id": search_id, "run_id": run_id, "generation_id": generation_id, "generation": index,
            "slot": None if status == CandidateStatus.REJECTED else slot, "genome": genome.to_dict(),
            "canonical": genome.canonical(), "hash": genome.hash(), "mutation": "kernel_size of block 1",
            "status": status, "flops": cost.flops,
            "params": cost.params, "predicted_latency_s": STM32F746G_DISCO.predicted_latency_s(cost.flops),
            "flash_bytes": cost.flash_bytes, "peak_ram_bytes": cost.peak_ram_bytes,
            "fits_device": STM32F746G_DISCO.fits(cost),
            "rejection_reason": "over the Flops threshold" if status == CandidateStatus.REJECTED else None,
            "val_acc_background": accs[0] if trained else None, "val_acc_grasp": accs[1] if trained else None,
            "val_acc_dont_grasp": accs[2] if trained else None,
            "val_acc_mean": sum(accs) / 3 if trained else None, "val_loss": rng.uniform(0.1, 2) if trained else None,
            "penalty": 1 - sum(accs) / 3 if trained else None, "epochs_run": 5 if trained else None,
            "train_seconds": rng.uniform(10, 300) if trained else None, "worker": "bench-worker",
            "error": "diverged" if status == CandidateStatus.FAILED else None,
        })
    return rows


def seed_database(url: str, seed: int) -> tuple[int, list[int], str, float]:
    """Team, search, 10,000 candidates; (search id, run ids, API key, insert seconds)."""
    store = Store(sessionmaker_for(url))
    team, key = store.create_team("bench")
    request = SearchRequest(dataset="synthetic", flops_multipliers=list(RUNS), generations=GENERATIONS_PER_RUN,
                            children=CHILDREN, epochs=5)
    search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    rng = random.Random(seed)
    genomes = [(g, genome_cost(g)) for g in (random_genome(rng) for _ in range(2000))]
    started = time.perf_counter()
    with store.session_factory.begin() as session:
        run_ids = list(session.scalars(text("SELECT id FROM runs WHERE search_id = :s ORDER BY id"), {"s": search_id}))
        for run_id, index in itertools.product(run_ids, range(1, GENERATIONS_PER_RUN + 1)):
            generation = Generation(run_id=run_id, index=index, status=GenerationStatus.CLOSED, attempts=CHILDREN)
            session.add(generation)
            session.flush()
            session.execute(insert(Candidate), _candidate_rows(search_id, run_id, generation.id, index, rng, genomes))
    with store.session_factory.begin() as session:  # fresh statistics, as autovacuum would gather
        session.execute(text("ANALYZE"))
    return search_id, run_ids, key, time.perf_counter() - started


def request_plan(run_ids: list[int], n: int) -> list[dict[str, Any]]:
    filters: list[dict[str, Any]] = [{}, {"run": run_ids[1]}, {"status": CandidateStatus.SUCCEEDED.value},
                                     {"generation": 10}, {"run": run_ids[2], "status": [s.value for s in RANKED]}]
    combos = list(itertools.product(SORTS, OFFSETS, filters))
    random.Random(1).shuffle(combos)
    return [{"limit": PAGE, "offset": o, "sort": s, **f} for s, o, f in itertools.islice(itertools.cycle(combos), n)]


def measure(base: str, key: str, search_id: int, plan: list[dict[str, Any]]) -> tuple[list[float], list[int]]:
    """Per-request wall times (ms) and item counts, in plan order."""
    url = f"/api/v1/searches/{search_id}/candidates"
    timings: list[float] = []
    items: list[int] = []
    with httpx.Client(base_url=base, headers={"Authorization": f"Bearer {key}"}, timeout=30) as client:
        for params in plan[:20]:  # warm-up: connection pools, statement caches
            client.get(url, params=params).raise_for_status()
        for params in plan:
            started = time.perf_counter()
            response = client.get(url, params=params)
            body = response.json()
            timings.append((time.perf_counter() - started) * 1000)
            response.raise_for_status()
            items.append(len(body["items"]))
    return timings, items


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1)))]


def run_api(url: str, redis_url: str, n_requests: int) -> tuple[float, list[dict[str, Any]], list[float], list[int],
                                                              float]:
    """Seed ``url``, serve it, time the request plan; (insert s, plan, timings ms, items per page, server CPU ms)."""
    upgrade(url)
    search_id, run_ids, key, insert_s = seed_database(url, seed=0)
    port = free_port()
    env = {**os.environ, "AFFNAS_DATABASE_URL": url, "AFFNAS_REDIS_URL": redis_url,
           "AFFNAS_DATA_DIR": str(ROOT / ".affnas" / "bench")}
    server = subprocess.Popen([str(Path(sys.executable).parent / "affnas"), "serve", "--port", str(port)],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 30
        while True:
            try:
                httpx.get(f"{base}/api/v1/health", timeout=1)
                break
            except httpx.TransportError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        plan = request_plan(run_ids, n_requests)
        cpu_before = process_cpu_s(server.pid)
        timings, items = measure(base, key, search_id, plan)
        server_cpu_ms = (process_cpu_s(server.pid) - cpu_before) * 1000 / (len(plan) + 20)
    finally:
        server.terminate()
        server.wait(timeout=20)
    return insert_s, plan, timings, items, server_cpu_ms


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--requests", type=int, default=400)
    args = parser.parse_args()

    name, url = services.create_database("bench")
    try:
        with services.claimed_redis_db() as redis_db:
            insert_s, plan, timings, items, server_cpu_ms = run_api(url, services.redis_url(redis_db), args.requests)
    finally:
        dispose_engines()
        services.drop_database(name)

    result = {
        "candidates": len(RUNS) * GENERATIONS_PER_RUN * CHILDREN, "bulk_insert_s": round(insert_s, 2),
        "requests": len(timings), "page_size": PAGE, "items_returned": sum(items),
        "p50_ms": round(percentile(timings, 50), 2), "p95_ms": round(percentile(timings, 95), 2),
        "p99_ms": round(percentile(timings, 99), 2), "mean_ms": round(statistics.fmean(timings), 2),
        "max_ms": round(max(timings), 2), "api_process_cpu_ms_per_request": round(server_cpu_ms, 2),
        "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count(),
    }
    print(f"GET /api/v1/searches/{{id}}/candidates, limit={PAGE}, {result['candidates']} candidates in PostgreSQL; "
          f"{len(timings)} sequential requests over one keep-alive connection to `affnas serve` (uvicorn, 1 process) "
          f"cycling sorts {', '.join(SORTS)}, offsets {', '.join(map(str, OFFSETS))} "
          "and run/status/generation filters; client-side wall time per request (send → JSON parsed).")
    print(json.dumps(result))
    full = [ms for ms, n in zip(timings, items, strict=True) if n == PAGE]
    print(f"full pages of {PAGE}: {len(full)} requests, p50 {percentile(full, 50):.2f} ms, "
          f"p95 {percentile(full, 95):.2f} ms, p99 {percentile(full, 99):.2f} ms")
    by_sort: dict[str, list[float]] = {}
    for params, ms in zip(plan, timings, strict=True):
        by_sort.setdefault(params["sort"], []).append(ms)
    print("p95 ms by sort: " + json.dumps({k: round(percentile(v, 95), 1) for k, v in by_sort.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
