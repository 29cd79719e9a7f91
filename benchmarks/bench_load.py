"""Load: many concurrent clients on a real stack while its workers train.

What it does (``testkit/stack.py``: a fresh PostgreSQL database, its own Redis database
number, `affnas serve` and `affnas worker` processes, a registered synthetic dataset; the
deployment defaults of heartbeats and reconciler passes, every 5 s):

1. starts ``--workers`` workers and, for each of 5 teams, a search long enough to keep
   them training for the whole run;
2. runs ``--clients`` concurrent clients (asyncio, one keep-alive connection each, 10 per
   team) for ``--seconds``; each loops over: a page of its team's candidates (the API's
   default page of 50, a random sort and offset, 45 %), one of its searches (25 %), its
   searches list (20 %), submitting a small search (10 %), and waits a think time drawn
   uniformly from 0 to twice ``--think-s`` before its first request and after each answer
   (a dashboard polling about once a second; ``--think-s 0`` is a closed loop that
   measures the API's capacity instead);
3. prints, per kind of request, how many were sent, the errors (any answer but 2xx, or no
   answer) and the client-side latency percentiles (send → body read), and the same for
   every GET together, with the goal (zero errors, GET p95 ≤ 250 ms).

    .venv/bin/python -m benchmarks.bench_load [--clients 50] [--seconds 60] [--workers 2] [--think-s 1]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import random
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.states import CandidateStatus
from testkit.stack import SMALL_DATASET, Stack, open_stack

TEAMS = 5
SORTS = ("id", "-flops", "penalty", "-val_accuracy.mean", "train_seconds")
BACKGROUND = {"dataset": SMALL_DATASET, "flops_multipliers": [0.5, 1.0], "generations": 40, "children": 6,
              "epochs": 3, "patience": 3, "final_epochs": 2}
SMALL = {"dataset": SMALL_DATASET, "flops_multipliers": [1.0], "generations": 1, "children": 2, "epochs": 1,
         "final_epochs": 1}
GET_P95_GOAL_MS = 250.0
PRODUCTION_TIMING = {"AFFNAS_HEARTBEAT_S": "5", "AFFNAS_STALE_AFTER_S": "30", "AFFNAS_RECONCILE_INTERVAL_S": "5"}
"""The defaults of a deployment (the end-to-end stack beats and reconciles every second to be quick)."""


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1)))] if ordered else float("nan")


async def client_loop(base: str, key: str, search_ids: list[int], deadline: float, rng: random.Random,
                      think_s: float, samples: dict[str, list[float]], errors: dict[str, list[str]]) -> None:
    headers = {"Authorization": f"Bearer {key}"}
    if think_s:
        await asyncio.sleep(rng.uniform(0, 2 * think_s))  # clients arrive over a think time, not all at once
    async with httpx.AsyncClient(base_url=f"{base}/api/v1", headers=headers, timeout=60) as client:
        while time.monotonic() < deadline:
            roll = rng.random()
            sid = rng.choice(search_ids)
            if roll < 0.45:
                kind, request = "GET candidates", client.get(
                    f"/searches/{sid}/candidates",
                    params={"sort": rng.choice(SORTS), "offset": rng.choice((0, 0, 20, 100))})
            elif roll < 0.70:
                kind, request = "GET search", client.get(f"/searches/{sid}")
            elif roll < 0.90:
                kind, request = "GET searches", client.get("/searches", params={"limit": 50})
            else:
                kind, request = "POST search", client.post("/searches", json={**SMALL, "seed": rng.randrange(10**6)})
            started = time.perf_counter()
            try:
                response = await request
                await response.aread()
                elapsed_ms = (time.perf_counter() - started) * 1000
                samples[kind].append(elapsed_ms)
                if not 200 <= response.status_code < 300:
                    errors[kind].append(f"{response.status_code} {response.text[:200]}")
                elif kind == "POST search":
                    search_ids.append(response.json()["id"])
            except httpx.HTTPError as exc:
                errors[kind].append(f"{type(exc).__name__}: {exc}")
            if think_s:
                await asyncio.sleep(rng.uniform(0, 2 * think_s))


def prepare(stack: Stack, workers: int, api_processes: int = 1) -> list[tuple[str, list[int]]]:
    if api_processes != 1:
        stack.kill("api", 15)
        stack.start_api(processes=api_processes)
    for i in range(workers):
        stack.start_worker(f"load-w{i + 1}")
    teams = []
    for t in range(TEAMS):
        key = stack.affnas("team", "create", f"load-{t}").stdout.strip().splitlines()[-1]
        with httpx.Client(base_url=f"{stack.base_url}/api/v1", headers={"Authorization": f"Bearer {key}"},
                          timeout=60) as c:
            response = c.post("/searches", json={**BACKGROUND, "seed": t})
            assert response.status_code == 201, response.text
            teams.append((key, [response.json()["id"]]))
    return teams


async def load(stack: Stack, teams: list[tuple[str, list[int]]], clients: int, seconds: float, think_s: float) -> tuple[
        dict[str, list[float]], dict[str, list[str]]]:
    samples: dict[str, list[float]] = defaultdict(list)
    errors: dict[str, list[str]] = defaultdict(list)
    deadline = time.monotonic() + seconds
    rng = random.Random(0)
    tasks = [client_loop(stack.base_url, *teams[i % len(teams)], deadline, random.Random(rng.random()), think_s,
                         samples, errors) for i in range(clients)]
    await asyncio.gather(*tasks)
    return samples, errors


def summary(samples: dict[str, list[float]], errors: dict[str, list[str]], seconds: float) -> dict[str, Any]:
    kinds: dict[str, Any] = {}
    for kind in sorted(samples):
        values = samples[kind]
        kinds[kind] = {"requests": len(values), "errors": len(errors.get(kind, [])),
                       "p50_ms": round(percentile(values, 50), 1), "p95_ms": round(percentile(values, 95), 1),
                       "p99_ms": round(percentile(values, 99), 1), "max_ms": round(max(values), 1)}
    gets = [v for kind, values in samples.items() if kind.startswith("GET") for v in values]
    return {
        "kinds": kinds,
        "all_get": {"requests": len(gets), "p50_ms": round(percentile(gets, 50), 1),
                    "p95_ms": round(percentile(gets, 95), 1), "p99_ms": round(percentile(gets, 99), 1)},
        "requests_per_s": round(sum(len(v) for v in samples.values()) / seconds, 1),
        "errors": sum(len(v) for v in errors.values()),
        "error_examples": [e for values in errors.values() for e in values][:5],
    }


def run(clients: int, seconds: float, workers: int, think_s: float, api_processes: int = 1) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp, open_stack(Path(tmp), n_images=320, env=PRODUCTION_TIMING) as stack:
        teams = prepare(stack, workers, api_processes)
        time.sleep(3)  # the workers are training before the clients start
        pids = {name: proc.pid for name, proc in stack.procs.items()}
        cpu_before = {name: process_cpu_s(pid) for name, pid in pids.items()}
        samples, errors = asyncio.run(load(stack, teams, clients, seconds, think_s))
        cpu_share = {name: round((process_cpu_s(pid) - cpu_before[name]) / seconds, 2) for name, pid in pids.items()}
        with httpx.Client(base_url=f"{stack.base_url}/api/v1", headers={"Authorization": f"Bearer {teams[0][0]}"},
                          timeout=60) as c:
            runs = c.get(f"/searches/{teams[0][1][0]}").json()["runs"]
            trained = sum(r["candidate_counts"][CandidateStatus.SUCCEEDED] for r in runs)
        report = summary(samples, errors, seconds)
        report["children_trained_meanwhile_in_one_background_search"] = trained
        report["cpu_cores_used"] = cpu_share
        return report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--think-s", type=float, default=1.0, help="mean think time between a client's requests")
    parser.add_argument("--api-processes", type=int, default=1, help="`affnas serve --processes`")
    args = parser.parse_args()
    print(f"machine: {platform.platform()}, Python {platform.python_version()}, {os.cpu_count()} CPUs")
    report = run(args.clients, args.seconds, args.workers, args.think_s, args.api_processes)
    print(f"{args.clients} clients (think time 0..{2 * args.think_s:g} s) for {args.seconds:.0f} s against "
          f"`affnas serve` (uvicorn, 1 process) while {args.workers} workers train; client-side latency per "
          "request (send → body read):")
    for kind, figures in report["kinds"].items():
        print(f"  {kind:<15} {figures['requests']:>6} requests, {figures['errors']} errors, "
              f"p50 {figures['p50_ms']} ms, p95 {figures['p95_ms']} ms, p99 {figures['p99_ms']} ms")
    get = report["all_get"]
    met = report["errors"] == 0 and get["p95_ms"] <= GET_P95_GOAL_MS
    print(f"  every GET      {get['requests']:>6} requests, p50 {get['p50_ms']} ms, p95 {get['p95_ms']} ms, "
          f"p99 {get['p99_ms']} ms; goal: zero errors and GET p95 ≤ {GET_P95_GOAL_MS:.0f} ms: "
          f"{'met' if met else 'NOT met'}")
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
