"""The orchestration at scale: simulated workers, many active searches, a million candidate rows, queued jobs.

Run from the repository root (PostgreSQL on 127.0.0.1:5432 and Redis on 127.0.0.1:6379)::

    .venv/bin/python -m benchmarks.bench_scale                      # every measurement, small
    .venv/bin/python -m benchmarks.bench_scale --only throughput --workers 1,8,32,64 --measure-s 60
    .venv/bin/python -m benchmarks.bench_scale --only planner --searches 10,100,1000
    .venv/bin/python -m benchmarks.bench_scale --only reads --rows 1000000 --read-searches 1000
    .venv/bin/python -m benchmarks.bench_scale --only redis --jobs 10000

Measurements (each alone with ``--only``, several with it repeated):

- ``throughput`` (:mod:`benchmarks.scale_throughput`): results per second and worker utilisation with
  N ``affnas worker`` processes on the simulated trainer, their memory;
- ``planner`` (:mod:`benchmarks.scale_planner`): a reconciler pass and ``planner.finish``'s transaction
  with 10, 100, 1,000 active searches of 20 teams;
- ``reads`` (:mod:`benchmarks.scale_reads`): GET latency of a candidates page, a search and the
  scatter data with that many candidate rows in PostgreSQL, the load time, EXPLAIN of the queries;
- ``redis`` (:mod:`benchmarks.scale_redis`): Redis memory per queued job.

The raw results go to ``benchmarks/results/scale-<UTC time>.json`` (:mod:`benchmarks.records`), written
again after each measurement so a run stopped half-way keeps what it measured; BENCHMARKS.md's
scale tables come from it (:mod:`benchmarks.table_scale`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import Any

from benchmarks.records import RESULTS, provenance, write_results
from benchmarks.scale_planner import reconciler_and_planner
from benchmarks.scale_reads import reads
from benchmarks.scale_redis import redis_memory
from benchmarks.scale_throughput import throughput

MEASUREMENTS = ("throughput", "planner", "reads", "redis")
COMMAND = [".venv/bin/python", "-m", "benchmarks.bench_scale"]


def _counts(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"a comma-separated list of whole numbers, not {text!r}") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"every number must be at least 1, not {text!r}")
    return values


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bench_scale", description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--only", action="append", choices=MEASUREMENTS, help="measurements to run (default: all)")
    p.add_argument("--workers", type=_counts, default=[1], help="throughput: worker counts, e.g. 1,8,32,64")
    p.add_argument("--measure-s", type=float, default=8.0, help="throughput: the measured window, seconds")
    p.add_argument("--warmup-s", type=float, default=3.0, help="throughput: from the first start to the window")
    p.add_argument("--child-s", type=float, default=1.0, help="throughput: a typical child's simulated training, s")
    p.add_argument("--searches", type=_counts, default=[10], help="planner: active searches, e.g. 10,100,1000")
    p.add_argument("--teams", type=int, default=20, help="planner: the teams the searches belong to")
    p.add_argument("--passes", type=int, default=5, help="planner: reconciler passes timed")
    p.add_argument("--finishes", type=int, default=10, help="planner: planner.finish transactions timed")
    p.add_argument("--rows", type=int, default=10_000, help="reads: candidate rows loaded")
    p.add_argument("--read-searches", type=int, default=10, help="reads: searches the rows belong to")
    p.add_argument("--big-share", type=float, default=0.1, help="reads: the share of the rows in one big search")
    p.add_argument("--requests", type=int, default=5, help="reads: timed requests per route")
    p.add_argument("--jobs", type=int, default=1000, help="redis: jobs enqueued")
    p.add_argument("--out", type=Path, default=None, help="the results file (default benchmarks/results/scale-*.json)")
    return p


def _plan(args: argparse.Namespace, tmp: Path) -> list[tuple[str, Callable[[], Any]]]:
    wanted = args.only or list(MEASUREMENTS)
    plan: list[tuple[str, Callable[[], Any]]] = []
    if "redis" in wanted:
        plan.append(("redis", lambda: redis_memory(args.jobs)))
    if "planner" in wanted:
        plan += [(f"planner/{n}", partial(reconciler_and_planner, n, args.teams, args.passes, args.finishes))
                 for n in args.searches]
    if "reads" in wanted:
        plan.append(("reads", lambda: reads(tmp, args.rows, args.read_searches, args.big_share, args.requests)))
    if "throughput" in wanted:
        plan += [(f"throughput/{n}", partial(throughput, tmp, n, args.measure_s, args.warmup_s, args.child_s))
                 for n in args.workers]
    return plan


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Every measurement of the plan in turn; the record is written after each one."""
    out = args.out or RESULTS / f"scale-{datetime.now(UTC):%Y%m%d-%H%M}.json"
    record: dict[str, Any] = {**provenance("scale", COMMAND), "settings": {
        k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}, "results": {}, "finished": False}
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="affnas-scale-") as tmp:
        for name, measure in _plan(args, Path(tmp)):
            t = time.monotonic()
            result = measure()
            result["seconds"] = round(time.monotonic() - t, 1)
            result["load_average_after"] = list(os.getloadavg())
            record["results"][name] = result
            record["wall_s"] = round(time.monotonic() - started, 1)
            write_results(out, record)
            print(f"{name}: {json.dumps({k: v for k, v in result.items() if k != 'explain'})}", flush=True)
    record["finished"] = True
    write_results(out, record)
    print(f"results: {out}")
    return record


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    for name in ("measure_s", "warmup_s", "child_s"):
        if getattr(args, name) <= 0:
            parser().error(f"--{name.replace('_', '-')} must be positive")
    if not 0 <= args.big_share < 1:
        parser().error("--big-share must be in [0, 1)")
    run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
