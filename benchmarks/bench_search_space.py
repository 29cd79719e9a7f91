"""Throughput of the torch-free search-space library on one core.

    .venv/bin/python benchmarks/bench_search_space.py

1. Genome counting: ``genome_cost`` (flops, params, flash, peak RAM, mask size) over a pool of
   seeded random genomes from the default space, timed over several rounds; also
   ``genome_flops`` alone, which is what the mutation loop calls. Goal: >= 10,000 genomes/s.
2. Mutation with rejection: ``spawn_children`` with N_c = 8 at the Flops thresholds of the
   paper's multipliers. Each threshold runs a chain of generations from the minimal parent; the
   next parent is the child with the most Flops, so that the chain climbs to the threshold and
   stays there, where most children are rejected (the worst case for a search).

The process pins itself to one CPU when the OS allows it (the library is single-threaded
Python). It prints what it measured and how, then one JSON line with every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from search_space.cost import genome_cost, genome_flops
from search_space.devices import PAPER_MULTIPLIERS, flops_threshold
from search_space.mutation import ChildGenerationError, spawn_children
from search_space.space import DEFAULT_SPACE, minimal_parent, random_genome
from testkit.limits import flops_only

COUNT_GOAL_PER_S = 10_000


def pin_to_one_cpu() -> str:
    if not hasattr(os, "sched_setaffinity"):
        return "not pinned (no sched_setaffinity on this OS)"
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return f"pinned to CPU {cpus[-1]} of {len(cpus)} available"


def machine() -> dict[str, Any]:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "cpus": os.cpu_count(),
        "load_1min": load,
    }


def bench_counting(pool_size: int, rounds: int, seed: int) -> dict[str, Any]:
    rng = random.Random(seed)
    pool = [random_genome(rng, DEFAULT_SPACE) for _ in range(pool_size)]
    for g in pool[:200]:  # warm-up
        genome_cost(g)
    results: dict[str, Any] = {
        "pool": pool_size,
        "rounds": rounds,
        "seed": seed,
        "mean_blocks": statistics.fmean(len(g.blocks) for g in pool),
        "median_mflops": statistics.median(genome_flops(g) for g in pool) / 1e6,
    }
    for name, fn in (("genome_cost", genome_cost), ("genome_flops", genome_flops)):
        rates, cpu_rates = [], []
        for _ in range(rounds):
            start, cpu_start = time.perf_counter(), time.process_time()
            for g in pool:
                fn(g)
            rates.append(pool_size / (time.perf_counter() - start))
            cpu_rates.append(pool_size / (time.process_time() - cpu_start))
        results[name] = {
            "median_per_s": statistics.median(rates),
            "min_per_s": min(rates),
            "max_per_s": max(rates),
            "median_per_cpu_s": statistics.median(cpu_rates),
        }
    return results


def bench_spawning(generations: int, n_children: int, seed: int) -> list[dict[str, Any]]:
    out = []
    for multiplier in PAPER_MULTIPLIERS:
        threshold = flops_threshold(multiplier)
        rng = random.Random(seed)
        parent = minimal_parent(DEFAULT_SPACE)
        children = rejected = attempts = failures = 0
        start, cpu_start = time.perf_counter(), time.process_time()
        for _ in range(generations):
            try:
                off = spawn_children(parent, DEFAULT_SPACE, n_children, flops_only(threshold), rng)
            except ChildGenerationError as exc:
                failures += 1
                children += len(exc.children)
                rejected += len(exc.rejected)
                attempts += exc.attempts
                break
            children += len(off.children)
            rejected += len(off.rejected)
            attempts += off.attempts
            parent = max(off.children, key=lambda c: (c.flops, c.genome.canonical())).genome
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
        out.append(
            {
                "multiplier": multiplier,
                "threshold_flops": threshold,
                "generations": generations,
                "children": children,
                "rejected_children": rejected,
                "mutations_drawn": attempts,
                "rejected_share": rejected / (children + rejected) if children + rejected else 0.0,
                "failed_generations": failures,
                "wall_s": wall,
                "cpu_s": cpu,
                "children_per_s": children / wall,
                "children_per_cpu_s": children / cpu,
                "mutations_per_s": attempts / wall,
                "final_parent_mflops": genome_flops(parent) / 1e6,
            }
        )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--pool", type=int, default=5000, help="random genomes to count (default %(default)s)")
    parser.add_argument("--rounds", type=int, default=5, help="timed passes over the pool (default %(default)s)")
    parser.add_argument("--generations", type=int, default=400, help="generations per threshold (default %(default)s)")
    parser.add_argument("--children", type=int, default=8, help="N_c (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    pinned = pin_to_one_cpu()
    info = machine()
    print("search_space throughput, one core")
    print(f"  machine: {info['platform']}, {info['processor']}, {info['cpus']} CPUs, {pinned}")
    print(f"  python {info['python']} ({info['implementation']}); 1-minute load average at start: {info['load_1min']}")

    counting = bench_counting(args.pool, args.rounds, args.seed)
    print(
        f"\ncounting: {counting['pool']} random genomes from the default space (seed {counting['seed']}, "
        f"mean {counting['mean_blocks']:.1f} blocks, median {counting['median_mflops']:.1f} MFlops), "
        f"{counting['rounds']} timed passes each"
    )
    for name in ("genome_cost", "genome_flops"):
        r = counting[name]
        print(
            f"  {name:13s} median {r['median_per_s']:>9,.0f} genomes/s  "
            f"(min {r['min_per_s']:,.0f}, max {r['max_per_s']:,.0f}); "
            f"{r['median_per_cpu_s']:,.0f} per CPU second"
        )
    met = counting["genome_cost"]["median_per_s"] >= COUNT_GOAL_PER_S
    print(f"  goal >= {COUNT_GOAL_PER_S:,}/s for genome_cost: {'met' if met else 'NOT met'}")

    spawning = bench_spawning(args.generations, args.children, args.seed)
    print(
        f"\nspawn_children: N_c = {args.children}, {args.generations} generations per threshold from the minimal "
        "parent, next parent = the child with the most flops;\n  rejected = distinct over-threshold genomes "
        "recorded, share = rejected / (children + rejected), mutations = every draw (duplicates included)"
    )
    print(
        "  multiplier   threshold  children  rejected  share  mutations  wall s  children/s  mutations/s"
        "  children/CPU s"
    )
    for r in spawning:
        print(
            f"  {r['multiplier']:>10}  {r['threshold_flops']:>10,}  {r['children']:>8}  {r['rejected_children']:>8}  "
            f"{r['rejected_share']:>5.1%}  {r['mutations_drawn']:>9}  {r['wall_s']:>6.2f}  "
            f"{r['children_per_s']:>10,.0f}  {r['mutations_per_s']:>11,.0f}  {r['children_per_cpu_s']:>14,.0f}"
            + (f"  ({r['failed_generations']} generation failed)" if r["failed_generations"] else "")
        )

    print(
        json.dumps(
            {
                "benchmark": "search_space",
                "machine": {**info, "pinning": pinned},
                "args": vars(args),
                "counting": counting,
                "spawn_children": spawning,
                "count_goal_per_s": COUNT_GOAL_PER_S,
                "count_goal_met": met,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
