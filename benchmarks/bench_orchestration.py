"""Orchestration overhead per candidate and worker utilisation, on a real stack.

Run from the repository root (PostgreSQL and Redis on their standard ports)::

    .venv/bin/python -m benchmarks.bench_orchestration

1. **Overhead** (goal: median ≤ 50 ms). One worker, one run, one child per generation,
   so every child is enqueued the moment its predecessor's result commits and never
   waits behind other work. Per child: (result committed − row inserted and enqueued)
   − the child's own ``train_seconds``. What remains is the orchestration: the enqueue,
   RQ's dequeue, the claim transaction, loading the (cached) dataset and building the
   network, the result transaction with the generation barrier and the next spawn.
2. **Utilisation** (goal ≥ 90 %). Two workers on a two-threshold search with four
   children per generation: busy time (Σ over children and final trainings of
   finished − started) / (2 × the span from the first start to the last finish).

Timestamps are the ones the store records (``created_at``, ``started_at``,
``finished_at``); they are read straight from PostgreSQL.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import psycopg

from core.states import CandidateStatus, FinalStatus, SearchStatus
from testkit.stack import Stack, open_stack


def _rows(stack: Stack, sql: str) -> list[tuple[Any, ...]]:
    with psycopg.connect(stack.database_url.replace("postgresql+psycopg", "postgresql")) as conn:
        return conn.execute(sql).fetchall()


def overhead(tmp: Path, generations: int, epochs: int) -> dict[str, Any]:
    with open_stack(tmp / "overhead", n_images=320) as stack:
        stack.start_worker("bench-w1")
        warmup = stack.wait(stack.submit(flops_multipliers=[1.0], generations=1, children=1, epochs=1, seed=99,
                                         final_epochs=1)["id"])
        assert warmup["status"] == SearchStatus.SUCCEEDED, warmup
        search = stack.wait(stack.submit(flops_multipliers=[1.0], generations=generations, children=1,
                                         epochs=epochs, seed=1, final_epochs=1)["id"], timeout_s=1800)
        assert search["status"] == SearchStatus.SUCCEEDED, search
        rows = _rows(stack, f"""SELECT extract(epoch FROM finished_at - created_at), train_seconds,
                                       extract(epoch FROM started_at - created_at), (genome->>'input_size')::int
                                FROM candidates WHERE status = '{CandidateStatus.SUCCEEDED}' ORDER BY id""")
    # A child whose input size no earlier child (the warm-up's included) used also waits for the host's
    # one-off preprocessing of the dataset at that size; it is reported apart.
    seen: set[int] = {rows[0][3]}
    known: list[tuple[Any, Any, Any]] = []
    new: list[tuple[Any, Any, Any]] = []
    for total, train, wait, size in rows[1:]:
        (known if size in seen else new).append((total, train, wait))
        seen.add(size)
    overheads_ms = [(float(total) - float(train)) * 1000 for total, train, _ in known]
    return {
        "children": len(known) + len(new),
        "children_on_a_cached_input_size": len(known),
        "epochs_per_child": epochs,
        "overhead_ms_median": statistics.median(overheads_ms),
        "overhead_ms_p90": statistics.quantiles(overheads_ms, n=10)[-1] if len(known) >= 10 else max(overheads_ms),
        "first_at_new_input_size_ms_median": statistics.median(
            (float(t) - float(tr)) * 1000 for t, tr, _ in new) if new else None,
        "enqueue_to_start_ms_median": statistics.median(float(w) * 1000 for _, _, w in known),
        "train_seconds_median": statistics.median(float(tr) for _, tr, _ in known),
    }


def utilisation(tmp: Path, generations: int, epochs: int) -> dict[str, Any]:
    with open_stack(tmp / "utilisation", n_images=640) as stack:
        stack.start_worker("bench-u1")
        stack.start_worker("bench-u2")
        search = stack.wait(stack.submit(flops_multipliers=[0.5, 2.0], generations=generations, children=4,
                                         epochs=epochs, seed=2, final_epochs=3)["id"], timeout_s=1800)
        assert search["status"] == SearchStatus.SUCCEEDED, search
        sid = search["id"]
        spans = _rows(stack, f"""SELECT started_at, finished_at FROM candidates
                                 WHERE search_id = {sid} AND status = '{CandidateStatus.SUCCEEDED}'
                                 UNION ALL
                                 SELECT f.started_at, f.finished_at FROM final_models f JOIN runs r ON r.id = f.run_id
                                 WHERE r.search_id = {sid} AND f.status = '{FinalStatus.SUCCEEDED}'""")
    busy_s = sum((end - start).total_seconds() for start, end in spans)
    wall_s = (max(end for _, end in spans) - min(start for start, _ in spans)).total_seconds()
    return {
        "workers": 2,
        "jobs": len(spans),
        "busy_seconds": busy_s,
        "wall_seconds": wall_s,
        "utilisation": busy_s / (2 * wall_s),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--generations", type=int, default=30, help="children in the overhead run")
    parser.add_argument("--utilisation-generations", type=int, default=4)
    parser.add_argument("--epochs", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="affnas-bench-") as tmp:
        over = overhead(Path(tmp), args.generations, args.epochs)
        util = utilisation(Path(tmp), args.utilisation_generations, args.epochs)
    print(f"machine: {platform.platform()}, Python {platform.python_version()}, {platform.processor() or '?'}")
    print(f"overhead: {over['children']} children, one at a time on one worker, {over['epochs_per_child']} epochs "
          f"each; {over['children_on_a_cached_input_size']} at an input size already preprocessed")
    print(f"  median orchestration overhead {over['overhead_ms_median']:.1f} ms (p90 {over['overhead_ms_p90']:.1f} ms; "
          f"goal ≤ 50 ms), enqueue→start median {over['enqueue_to_start_ms_median']:.1f} ms, "
          f"training median {over['train_seconds_median']:.2f} s")
    if over["first_at_new_input_size_ms_median"] is not None:
        print(f"  first child at a new input size (includes preprocessing the dataset at that size): median "
              f"{over['first_at_new_input_size_ms_median']:.0f} ms")
    print(f"utilisation: 2 workers, {util['jobs']} jobs, busy {util['busy_seconds']:.1f} s over "
          f"{util['wall_seconds']:.1f} s wall → {100 * util['utilisation']:.1f} % (goal ≥ 90 %)")
    print(json.dumps({"overhead": over, "utilisation": util}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
