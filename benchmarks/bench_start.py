"""What starting a search costs: its first generation spawned and written, in the request that submits it.

What it does: creates a fresh PostgreSQL database (as the tests do: ``testkit/services.py``),
records a search of ``T`` thresholds × ``C`` children over a space of 16–20 blocks (so that
the start genome has enough distinct mutations), and times ``planner.start_search`` (spawning
every run's generation 1, its dedup lookups and its inserts, in one transaction), wall and
CPU time, for each (T, C) asked.

    .venv/bin/python benchmarks/bench_start.py [--sizes 7x8 32x16 32x32]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core import planner
from core.datasets.catalog import BUILTIN
from core.db.migrate import upgrade
from core.db.session import dispose_engines, sessionmaker_for
from core.orchestrator import create_search, in_transaction
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from testkit import services

SPACE = {"num_blocks": {"low": 16, "high": 20}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--sizes", nargs="+", default=["7x8", "32x16", "32x32"], help="THRESHOLDSxCHILDREN")
    args = parser.parse_args()
    name, url = services.create_database("bench")
    results = []
    try:
        upgrade(url)
        store = Store(sessionmaker_for(url))
        team, _ = store.create_team("bench")
        for size in args.sizes:
            thresholds, children = (int(part) for part in size.split("x"))
            request = SearchRequest(dataset="synthetic", flops_multipliers=[0.25 + i * 0.15 for i in range(thresholds)],
                                    generations=1, children=children, epochs=1, search_space=SPACE)
            search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"],
                                                                        STM32F746G_DISCO, request.resolved_space()))
            wall, cpu = time.perf_counter(), time.process_time()
            jobs = in_transaction(store.session_factory, lambda s, sid=search_id: planner.start_search(s, sid))
            wall_s, cpu_s = round(time.perf_counter() - wall, 3), round(time.process_time() - cpu, 3)
            results.append({"thresholds": thresholds, "children": children, "jobs": len(jobs), "wall_s": wall_s,
                            "cpu_s": cpu_s})
            print(f"{thresholds} thresholds × {children} children: {len(jobs)} children queued, "
                  f"{results[-1]['wall_s']} s wall, {results[-1]['cpu_s']} s CPU")
    finally:
        dispose_engines()
        services.drop_database(name)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
