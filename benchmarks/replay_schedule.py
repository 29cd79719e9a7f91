"""Replay a finished search's measured job durations on N workers under three queue orders.

Wall-clock times on this shared host swing by half from one hour to the next, so two demo
runs cannot show what an order of the queue would be worth. This replay can: it reads every
trained child's and every final training's measured duration (``finished_at - started_at``)
from a search's database, then simulates ``--workers`` workers taking jobs from one queue,
with the planner's generation barrier (a run's next generation is enqueued when its last
child finishes; after its last generation, its final training). Three orders:

- ``fifo``: every job at the back, as the service does;
- ``lagging run first``: a generation after the first goes to the front when no other
  still-searching run of the search is behind it;
- ``largest threshold first``: the search's largest-threshold run's jobs always go ahead.

It prints each makespan. Cached and rejected children take no worker time, as in the service.

    .venv/bin/python benchmarks/replay_schedule.py .affnas/affnas.sqlite3 [--search 1] [--workers 2]
"""

from __future__ import annotations

import argparse
import heapq
import sqlite3
from collections import defaultdict
from dataclasses import dataclass
from datetime import datetime


@dataclass(frozen=True)
class Work:
    run: int
    generation: int  # 0: the run's final training
    seconds: float


def _seconds(start: str, end: str) -> float:
    return (datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds()


def load(db: str, search: int) -> tuple[dict[int, dict[int, list[float]]], dict[int, float]]:
    """Per run: each generation's trained children's durations, and its final training's duration."""
    con = sqlite3.connect(db)
    children: dict[int, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    rows = con.execute("SELECT run_id, generation, started_at, finished_at FROM candidates WHERE search_id = ? "
                       "AND status = 'succeeded' AND started_at IS NOT NULL ORDER BY id", (search,)).fetchall()
    for run, generation, start, end in rows:
        children[run][generation].append(_seconds(start, end))
    finals = {run: _seconds(start, end) for run, start, end in con.execute(
        "SELECT f.run_id, f.started_at, f.finished_at FROM final_models f JOIN runs r ON r.id = f.run_id "
        "WHERE r.search_id = ? AND f.finished_at IS NOT NULL", (search,))}
    if not rows or not finals:
        raise SystemExit(f"search {search} in {db} has no finished children or final trainings to replay")
    return children, finals


FIFO, LAGGING_FIRST, LARGEST_FIRST = "fifo", "lagging run first", "largest threshold first"


def makespan(children: dict[int, dict[int, list[float]]], finals: dict[int, float], workers: int,
             order: str, largest: int) -> float:
    """When the last job ends, simulating ``workers`` workers on one queue in ``order`` (``largest``: that run's id)."""
    queue: list[tuple[int, int, Work]] = []  # (priority, sequence, work): a heap; smaller goes first
    current = {run: min(gens) for run, gens in children.items()}  # a generation of only cached children takes no time
    pending = {run: len(children[run][current[run]]) for run in children}
    searching = set(children)
    sequence = 0

    def push(work: Work, front: bool) -> None:
        nonlocal sequence
        sequence += 1
        heapq.heappush(queue, (-sequence if front else sequence, sequence, work))

    def enqueue(run: int, generation: int) -> None:
        behind = any(current[r] < generation for r in searching if r != run)
        lagging = generation > 1 and not behind
        front = lagging if order == LAGGING_FIRST else (order == LARGEST_FIRST and run == largest)
        jobs = [Work(run, generation, s) for s in children[run][generation]]
        for work in reversed(jobs) if front else jobs:
            push(work, front)

    for run in sorted(children):
        enqueue(run, current[run])
    running: list[tuple[float, int, Work]] = []
    now, free, started = 0.0, workers, 0
    while queue or running:
        while free and queue:
            work = heapq.heappop(queue)[2]
            started += 1
            heapq.heappush(running, (now + work.seconds, started, work))
            free -= 1
        now, _, done = heapq.heappop(running)
        free += 1
        if done.generation == 0:
            continue
        pending[done.run] -= 1
        if pending[done.run]:
            continue
        later = [g for g in children[done.run] if g > done.generation]
        if later:
            nxt = min(later)
            current[done.run] = nxt
            pending[done.run] = len(children[done.run][nxt])
            enqueue(done.run, nxt)
        else:
            searching.discard(done.run)
            if done.run in finals:
                push(Work(done.run, 0, finals[done.run]), order == LARGEST_FIRST and done.run == largest)
    return now


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("db", help="the search's SQLite database (the demo's: .affnas/affnas.sqlite3)")
    p.add_argument("--search", type=int, default=1)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    children, finals = load(args.db, args.search)
    work = sum(sum(sum(g) for g in gens.values()) for gens in children.values()) + sum(finals.values())
    con = sqlite3.connect(args.db)
    largest = con.execute("SELECT id FROM runs WHERE search_id = ? ORDER BY multiplier DESC LIMIT 1",
                          (args.search,)).fetchone()[0]
    print(f"search {args.search}: {sum(len(g) for gens in children.values() for g in gens.values())} trained "
          f"children and {len(finals)} final trainings, {work:.0f} s of measured work on {args.workers} workers")
    seconds = {order: makespan(children, finals, args.workers, order, largest)
               for order in (FIFO, LAGGING_FIRST, LARGEST_FIRST)}
    for order, makespan_s in seconds.items():
        print(f"  {order + ':':<25} {makespan_s:.0f} s ({makespan_s / seconds[FIFO] - 1:+.0%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
