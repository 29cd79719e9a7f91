"""The demo as a newcomer runs it: a fresh clone, ``./scripts/demo``, timed, and what its networks reach.

What it does: clones this checkout's ``HEAD`` into a new directory, runs ``./scripts/demo``
there (set-up included: the virtual environment and its pinned dependencies), and times the
whole command on the wall clock. Then it reads the demo's own stores, the SQLite database
and each run's ``metrics.json``, and prints per threshold the best network, its final
training and its test accuracy, the time each phase took (set-up and start, the search, the
final trainings), and the two goals of the demo: at most 10 minutes in all, and a ×1
network with a test grasp accuracy of at least 0.4.

    .venv/bin/python benchmarks/bench_demo.py [--keep] [-- DEMO ARGS...]

The figures depend on the machine being otherwise idle: the demo's two workers take both cores.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL_SECONDS = 600.0
GOAL_GRASP_AT_X1 = 0.4


def _seconds(start: str | None, end: str | None) -> float | None:
    if start is None or end is None:
        return None
    return (datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds()


def _shown(seconds: float | None) -> str:
    return "not recorded" if seconds is None else f"{seconds:.0f} s"


def _phases(db: sqlite3.Connection) -> dict[str, float | None]:
    submitted, = db.execute("SELECT min(created_at) FROM searches").fetchone()
    searched, = db.execute("SELECT max(finished_at) FROM candidates").fetchone()
    finished, = db.execute("SELECT max(finished_at) FROM final_models").fetchone()
    return {"search_s": _seconds(submitted, searched), "finals_s": _seconds(searched, finished)}


@dataclass(frozen=True)
class RunFigures:
    multiplier: float
    status: str
    best: str | None
    generation: int | None
    flops: int | None
    epochs_run: int | None
    train_seconds: float | None
    test_accuracy: dict[str, float] | None

    def row(self) -> str:
        acc = self.test_accuracy
        accuracy = " / ".join(f"{acc[k]:.3f}" for k in ("background", "grasp", "dont_grasp", "mean")) if acc else "-"
        flops = f"{self.flops / 1e6:.2f}" if self.flops else "-"
        seconds = f"{self.train_seconds:.0f}" if self.train_seconds else "-"
        return (f"| {self.multiplier:g} | {self.status} | `{self.best}` | {self.generation} | {flops} "
                f"| {self.epochs_run} | {seconds} | {accuracy} |")


def _runs(db: sqlite3.Connection, data_dir: Path) -> list[RunFigures]:
    rows = db.execute(
        "SELECT r.id, r.search_id, r.multiplier, r.status, c.canonical, c.generation, c.flops FROM runs r "
        "LEFT JOIN candidates c ON c.id = r.best_candidate_id ORDER BY r.multiplier").fetchall()
    runs = []
    for run_id, search_id, multiplier, status, canonical, generation, flops in rows:
        path = data_dir / "artifacts" / f"search-{search_id}" / f"run-{run_id}" / "metrics.json"
        metrics = json.loads(path.read_text()) if path.exists() else {}
        runs.append(RunFigures(multiplier, status, canonical, generation, flops, metrics.get("epochs_run"),
                               metrics.get("train_seconds"), metrics.get("test_accuracy")))
    return runs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--keep", action="store_true", help="keep the clone (its .affnas holds the demo's stores)")
    parser.add_argument("demo_args", nargs="*", help="arguments for ./scripts/demo, after --")
    args = parser.parse_args()
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip()
    clone = Path(tempfile.mkdtemp(prefix="affnas-demo-"))
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    print(f"fresh clone of {head} in {clone}; ./scripts/demo {' '.join(args.demo_args)}", flush=True)
    started = time.monotonic()
    log = clone / "demo-output.txt"
    with log.open("wb") as out:
        proc = subprocess.run(["./scripts/demo", *args.demo_args], cwd=clone, stdout=out, stderr=subprocess.STDOUT)
    total_s = time.monotonic() - started
    data_dir = clone / ".affnas"
    db = sqlite3.connect(data_dir / "affnas.sqlite3")
    phases, runs = _phases(db), _runs(db, data_dir)
    db.close()
    print(f"exit status {proc.returncode}; its output: {log}")
    print(f"wall time, set-up included: {total_s:.0f} s; search {_shown(phases['search_s'])}, "
          f"final trainings after it {_shown(phases['finals_s'])}\n")
    print("| × | status | best genome | gen. | MFlops | final epochs | final train s "
          "| test acc bg / grasp / dont / mean |")
    print("|---|---|---|---|---|---|---|---|")
    for run in runs:
        print(run.row())
    grasp_at_x1 = next((r.test_accuracy["grasp"] for r in runs if r.multiplier == 1.0 and r.test_accuracy), None)
    print()
    print(f"goal, at most {GOAL_SECONDS:.0f} s in all: {total_s:.0f} s, "
          f"{'holds' if total_s <= GOAL_SECONDS else 'does not hold'}")
    print(f"goal, ×1 test grasp accuracy at least {GOAL_GRASP_AT_X1}: "
          + ("no ×1 result" if grasp_at_x1 is None else
             f"{grasp_at_x1:.3f}, {'holds' if grasp_at_x1 >= GOAL_GRASP_AT_X1 else 'does not hold'}"))
    if args.keep or proc.returncode != 0:
        print(f"the clone is kept: {clone}")
    else:
        shutil.rmtree(clone)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
