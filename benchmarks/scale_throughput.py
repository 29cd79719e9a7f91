"""Results recorded per second and worker utilisation with N simulated ``affnas worker`` processes.

A real stack (:func:`testkit.stack.open_stack`: its own PostgreSQL database and Redis database number,
``affnas serve`` with its reconciler), N workers with ``AFFNAS_TRAINER=simulated``, the deployment's
heartbeat, staleness and reconciler intervals. Enough searches are submitted over HTTP that about
twice N children are trainable at any moment (2 runs × ``children`` each), with more generations than
the run lasts. Every figure comes from the candidates' ``started_at`` and ``finished_at`` in SQL:

- the *window* is ``[T0 + warmup_s, T0 + warmup_s + measure_s]``, T0 the first child's start;
- *results per second*: children whose ``finished_at`` falls in the window / ``measure_s``;
- *utilisation*: Σ over children of the overlap of ``[started_at, finished_at]`` (a child still running
  at the end: up to the end) with the window / (N × ``measure_s``). A child's span runs from its claim
  to its result's commit, so what utilisation misses is the time between a worker's jobs: RQ's dequeue,
  the job's start, and waiting for a core.
"""

from __future__ import annotations

import math
import statistics
import time
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from benchmarks.scale_common import connect, memory_kib
from core.datasets.catalog import synthetic_counts
from testkit.stack import SMALL_DATASET, SMALL_DATASET_IMAGES, Stack, open_stack
from worker.simulated import GFLOP

MULTIPLIERS = [0.75, 1.25]
TYPICAL_CHILD_FLOPS = 2.4e5
"""About the median Flops of these searches' children on the stack's small synthetic dataset (its input size is
small), calibrated from a run; each run reports its children's measured median span, the figure to read."""
DEPLOYMENT = {"AFFNAS_HEARTBEAT_S": "5", "AFFNAS_STALE_AFTER_S": "30", "AFFNAS_RECONCILE_INTERVAL_S": "5"}


def seconds_per_gflop(child_s: float, epochs: int) -> float:
    """The simulated trainer's setting that makes a child of :data:`TYPICAL_CHILD_FLOPS` train ``child_s`` seconds."""
    crops = (synthetic_counts({"n_images": SMALL_DATASET_IMAGES, "seed": 3}) or {})["train"]
    return child_s / (TYPICAL_CHILD_FLOPS * crops * epochs / GFLOP)


def _overlap_s(start: datetime, end: datetime, lo: datetime, hi: datetime) -> float:
    return max(0.0, (min(end, hi) - max(start, lo)).total_seconds())


def _spans(stack: Stack, search_ids: list[int]) -> list[tuple[datetime, datetime | None, bool]]:
    with connect(stack.database_url) as conn:
        return conn.execute("SELECT started_at, finished_at, simulated FROM candidates WHERE search_id = ANY(%s) "
                            "AND started_at IS NOT NULL", (search_ids,)).fetchall()


def _memory(stack: Stack, workers: list[str]) -> dict[str, Any]:
    figures = [m for m in (memory_kib(stack.procs[w].pid) for w in workers) if m]
    api = memory_kib(stack.procs["api"].pid)
    return {"workers_measured": len(figures), "worker_rss_kib_median": statistics.median(f["rss_kib"] for f in figures),
            "workers_rss_kib_sum": sum(f["rss_kib"] for f in figures),
            "workers_pss_kib_sum": sum(f["pss_kib"] for f in figures), "api_rss_kib": api and api["rss_kib"]}


def throughput(tmp: Path, workers: int, measure_s: float, warmup_s: float, child_s: float, epochs: int = 2,
               children: int = 8) -> dict[str, Any]:
    """One run with ``workers`` simulated workers (see the module)."""
    searches = max(1, math.ceil(2 * workers / (len(MULTIPLIERS) * children)))
    generations = math.ceil((warmup_s + measure_s) / child_s * 1.5) + 2
    env = {**DEPLOYMENT, "AFFNAS_TRAINER": "simulated", "AFFNAS_ALLOW_SIMULATED": "true",
           "AFFNAS_SIMULATED_SECONDS_PER_GFLOP": f"{seconds_per_gflop(child_s, epochs):.6g}"}
    with open_stack(tmp / f"throughput-{workers}", env=env) as stack:
        names = [f"scale-w{i}" for i in range(workers)]
        for name in names:
            stack.start_worker(name)
        stack.wait_workers(set(names), timeout_s=60 + 3 * workers)
        ids = [stack.submit(dataset=SMALL_DATASET, flops_multipliers=MULTIPLIERS, generations=generations,
                            children=children, epochs=epochs, seed=i, final_epochs=1)["id"] for i in range(searches)]
        deadline = time.monotonic() + 120
        while not (spans := _spans(stack, ids)) and time.monotonic() < deadline:
            time.sleep(0.2)
        if not spans:
            raise RuntimeError(f"no child started within 120 s:\n{stack.log('api')[-2000:]}")
        t0 = min(s for s, _, _ in spans)
        lo, hi = t0 + timedelta(seconds=warmup_s), t0 + timedelta(seconds=warmup_s + measure_s)
        while datetime.now(t0.tzinfo) < hi + timedelta(seconds=0.5):
            time.sleep(0.2)
        memory = _memory(stack, names)
        spans = _spans(stack, ids)
        with stack.client as c:
            for search_id in ids:
                c.post(f"/searches/{search_id}/cancel")
    busy_s = sum(_overlap_s(s, f or hi, lo, hi) for s, f, _ in spans)
    finished = [(s, f, sim) for s, f, sim in spans if f is not None and lo <= f < hi]
    durations = [(f - s).total_seconds() for s, f, _ in finished]
    return {
        "workers": workers, "searches": searches, "runs_per_search": len(MULTIPLIERS), "children": children,
        "generations": generations, "epochs": epochs, "child_s_target": child_s, "warmup_s": warmup_s,
        "measure_s": measure_s, "results_in_window": len(finished), "results_per_s": len(finished) / measure_s,
        "busy_s": busy_s, "utilisation": busy_s / (workers * measure_s),
        "child_s_median": statistics.median(durations) if durations else None,
        "all_simulated": all(sim for _, _, sim in finished), "memory": memory,
    }
