"""The demo as a newcomer runs it: a fresh clone, ``./scripts/demo``, timed, and what its networks reach.

What it does: clones this checkout's ``HEAD`` into a new directory, runs ``./scripts/demo``
there (set-up included: the virtual environment and its pinned dependencies), and times the
whole command on the wall clock. Then it reads the demo's own stores, the SQLite database
and each run's ``metrics.json``, and prints per threshold the best network, its final
training and its test accuracy (PyTorch, and TensorFlow Lite Micro's fp32 and int8 runs of
the exported files), the time each phase took (set-up and start, the search, the final
trainings, the exit), and the two goals of the demo: at most 10 minutes in all, and a ×1
network with a test grasp accuracy of at least 0.4.

    .venv/bin/python benchmarks/bench_demo.py [--keep] [--note TEXT] [-- DEMO ARGS...]

Its raw results go to ``benchmarks/results/demo-<UTC time>.json`` (``--out`` to choose): the
command line, the machine (with its load average before and after: the figures depend on the
machine being otherwise idle, the demo's two workers take both cores), the commit, the phases and
every figure above. ``python -m benchmarks.tables`` makes BENCHMARKS.md's demo tables from them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from benchmarks.records import RESULTS, ROOT, git, machine, write_results

GOAL_SECONDS = 600.0
GOAL_GRASP_AT_X1 = 0.4
CLASSES = ("background", "grasp", "dont_grasp", "mean")


def _when(value: str | None) -> datetime | None:
    """A stored timestamp (naive ones are UTC) as an aware datetime."""
    if value is None:
        return None
    moment = datetime.fromisoformat(value)
    return moment if moment.tzinfo else moment.replace(tzinfo=UTC)


def _between(start: datetime | None, end: datetime | None) -> float | None:
    return None if start is None or end is None else (end - start).total_seconds()


def _shown(seconds: float | None) -> str:
    return "not recorded" if seconds is None else f"{seconds:.0f} s"


def _accuracy(acc: dict[str, float] | None) -> str:
    return " / ".join(f"{acc[k]:.3f}" for k in CLASSES) if acc else "-"


def phases(db: sqlite3.Connection, started: datetime, ended: datetime) -> dict[str, float | None]:
    """Set-up and start (until the search is submitted), the search, the final trainings after it, the exit."""
    submitted = _when(db.execute("SELECT min(created_at) FROM searches").fetchone()[0])
    searched = _when(db.execute("SELECT max(finished_at) FROM candidates").fetchone()[0])
    finished = _when(db.execute("SELECT max(finished_at) FROM final_models").fetchone()[0])
    return {"setup_s": _between(started, submitted), "search_s": _between(submitted, searched),
            "finals_s": _between(searched, finished), "exit_s": _between(finished, ended)}


def search_settings(db: sqlite3.Connection) -> dict[str, Any]:
    """What the demo searched with (its last search, the one it reports; ``prior``: the team's searches before it),
    and the device it judged fits on."""
    db.row_factory = sqlite3.Row
    rows = db.execute("SELECT s.*, d.name AS device, d.sram_bytes, d.flash_bytes AS device_flash_bytes "
                      "FROM searches s JOIN device_profiles d ON d.id = s.device_id ORDER BY s.id").fetchall()
    db.row_factory = None
    if not rows:
        return {}
    keys = ("strategy", "mutation_reach", "fidelity", "generations", "children", "epochs", "seed",
            "device", "sram_bytes", "device_flash_bytes")
    flags = ("inherit", "predictor", "prune", "warm_start")

    def settings_of(row: sqlite3.Row) -> dict[str, Any]:
        return ({k: row[k] for k in keys} | {k: bool(row[k]) for k in flags} | {"start": row["start"]}
                | {"flops_multipliers": json.loads(row["flops_multipliers"]), "recipe": json.loads(row["recipe"])})

    return settings_of(rows[-1]) | {"prior": [settings_of(row) for row in rows[:-1]]}


def runs(db: sqlite3.Connection, data_dir: Path) -> list[dict[str, Any]]:
    """Per threshold of the demo's (last) search: the best network, its final training and its test scores
    (``metrics.json``)."""
    rows = db.execute(
        "SELECT r.id, r.search_id, r.multiplier, r.status, c.canonical, c.generation, c.flops, c.peak_ram_bytes "
        "FROM runs r LEFT JOIN candidates c ON c.id = r.best_candidate_id "
        "WHERE r.search_id = (SELECT max(id) FROM searches) ORDER BY r.multiplier").fetchall()
    out = []
    for run_id, search_id, multiplier, status, canonical, generation, flops, peak_ram in rows:
        found = sorted((data_dir / "artifacts" / f"search-{search_id}" / f"run-{run_id}").glob("final-*/metrics.json"),
                       key=lambda p: int(p.parent.name.removeprefix("final-")))  # the run's best-ranked final first
        path = found[0] if found else data_dir / "artifacts" / f"search-{search_id}" / f"run-{run_id}" / "metrics.json"
        metrics = json.loads(path.read_text()) if path.exists() else {}
        tflite = metrics.get("tflite") or {}
        out.append({
            "multiplier": multiplier, "status": status, "best": canonical, "generation": generation,
            "flops": flops, "peak_ram_bytes": peak_ram, "epochs_run": metrics.get("epochs_run"),
            "best_epoch": metrics.get("best_epoch"), "max_epochs": (metrics.get("schedule") or {}).get("max_epochs"),
            "train_seconds": metrics.get("train_seconds"), "test_accuracy": metrics.get("test_accuracy"),
            "test_miou": metrics.get("test_miou"), "n_test": metrics.get("n_test"),
            "tflite": {"status": tflite.get("status"), "reason": tflite.get("reason") or tflite.get("error"),
                       "measured": tflite.get("measured"), "predicted": tflite.get("predicted"),
                       **{p: tflite[p] for p in ("fp32", "int8") if p in tflite}},
        })
    return out


def report(record: dict[str, Any]) -> None:
    """Print what ``record`` holds, as the benchmark always has."""
    p = record["phases"]
    print(f"exit status {record['exit_status']}; wall time, set-up included: {record['total_s']:.0f} s; "
          f"set-up and start {_shown(p['setup_s'])}, search {_shown(p['search_s'])}, final trainings after it "
          f"{_shown(p['finals_s'])}, exit {_shown(p['exit_s'])}\n")
    print("| × | status | best genome | gen. | MFlops | final epochs | final train s "
          "| test acc bg / grasp / dont / mean | TFLM fp32 | TFLM int8 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for run in record["runs"]:
        flops = f"{run['flops'] / 1e6:.2f}" if run["flops"] else "-"
        seconds = f"{run['train_seconds']:.0f}" if run["train_seconds"] else "-"
        tfl = run["tflite"]
        print(f"| {run['multiplier']:g} | {run['status']} | `{run['best']}` | {run['generation']} | {flops} "
              f"| {run['epochs_run']} | {seconds} | {_accuracy(run['test_accuracy'])} "
              f"| {_accuracy((tfl.get('fp32') or {}).get('test_accuracy'))} "
              f"| {_accuracy((tfl.get('int8') or {}).get('test_accuracy'))} |")
    grasp = record["goals"]["x1_test_grasp"]
    print(f"\ngoal, at most {GOAL_SECONDS:.0f} s in all: {record['total_s']:.0f} s, "
          f"{'holds' if record['goals']['time_holds'] else 'does not hold'}")
    print(f"goal, ×1 test grasp accuracy at least {GOAL_GRASP_AT_X1}: "
          + ("no ×1 result" if grasp is None else
             f"{grasp:.3f}, {'holds' if record['goals']['grasp_holds'] else 'does not hold'}"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--keep", action="store_true", help="keep the clone (its .affnas holds the demo's stores)")
    parser.add_argument("--note", default="", help="what else ran on the host meanwhile (kept in the results)")
    parser.add_argument("--out", type=Path, help="the results file (default: benchmarks/results/demo-<UTC>.json)")
    parser.add_argument("demo_args", nargs="*", help="arguments for ./scripts/demo, after --")
    args = parser.parse_args()
    head = git("rev-parse", "HEAD")
    machine_before = machine()
    clone = Path(tempfile.mkdtemp(prefix="affnas-demo-"))
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    print(f"fresh clone of {head[:7]} in {clone}; ./scripts/demo {' '.join(args.demo_args)}", flush=True)
    started_at, started = datetime.now(UTC), time.monotonic()
    log = clone / "demo-output.txt"
    with log.open("wb") as out:
        proc = subprocess.run(["./scripts/demo", *args.demo_args], cwd=clone, stdout=out, stderr=subprocess.STDOUT)
    total_s, ended_at = time.monotonic() - started, datetime.now(UTC)
    print(f"its output: {log}")
    data_dir = clone / ".affnas"
    db = sqlite3.connect(data_dir / "affnas.sqlite3")
    record: dict[str, Any] = {
        "benchmark": "demo", "command": ["python", "benchmarks/bench_demo.py", *sys.argv[1:]],
        "started_utc": started_at.isoformat(timespec="seconds"), "commit": head,
        "dirty": bool(git("status", "--porcelain", "--untracked-files=no")), "note": args.note,
        "machine": machine_before | {"load_average_after": list(os.getloadavg())},
        "demo_args": args.demo_args, "exit_status": proc.returncode, "total_s": total_s,
        "phases": phases(db, started_at, ended_at), "search": search_settings(db), "runs": runs(db, data_dir),
    }
    db.close()
    grasp = next((r["test_accuracy"]["grasp"] for r in record["runs"] if r["multiplier"] == 1.0
                  and r["test_accuracy"]), None)
    record["goals"] = {"seconds": GOAL_SECONDS, "time_holds": total_s <= GOAL_SECONDS, "x1_test_grasp": grasp,
                       "x1_test_grasp_at_least": GOAL_GRASP_AT_X1,
                       "grasp_holds": grasp is not None and grasp >= GOAL_GRASP_AT_X1}
    report(record)
    path = args.out or RESULTS / f"demo-{started_at:%Y%m%d-%H%M}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_results(path, record)
    print(f"results: {path}")
    if args.keep or proc.returncode != 0:
        print(f"the clone is kept: {clone}")
    else:
        shutil.rmtree(clone)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
