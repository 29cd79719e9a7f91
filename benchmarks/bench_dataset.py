"""A dataset of the real size: registration, preprocessing, a worker's memory and its first epoch's speed.

What it does, on a UMD-layout tree (``benchmarks.umd_sized`` writes one), each step a subprocess with a
fresh data directory of its own (``AFFNAS_DATA_DIR``, SQLite) whose memory is sampled from
``/proc/<pid>/status`` every ``--interval`` seconds (:mod:`benchmarks.rss_sampler`):

1. registration: ``affnas dataset add NAME --kind umd --path FRAMES`` (it lists the files and hashes every
   one the layout reads for the snapshot fingerprint); the fingerprint it cached is recorded;
2. preprocessing: the worker's own :func:`worker.datasets.load_splits` at each ``--input-size`` (the first
   decodes every file into the source pool, the rest resize that), into the data directory's cache;
3. training: ``affnas evaluate GENOME --dataset NAME --epochs E --threads T`` on that warm cache
   (:mod:`benchmarks.dataset_steps` times each training epoch); its memory series gives the peak and the
   growth over the epochs (mean of the last quarter of the training span minus the first quarter);
4. ``affnas bench-train GENOME --threads T`` ``--bench-rounds`` times (one before the training, the rest
   after), the bare training loop on random data of the same size, against the first epoch's images/s;
5. (unless ``--no-cold``) one epoch of ``affnas evaluate`` in another fresh data directory, on a cold cache:
   the first child a worker trains on a host decodes the dataset in its own process, then trains.

Steps 2, 3 and 5 set the allocator as ``affnas worker`` does (:mod:`worker.allocator`: freed memory up to
512 MiB stays with the process).

Writes ``benchmarks/results/dataset-<UTC>.json`` (``--out``), rewritten after each step; the table is
``python -m benchmarks.tables`` (:mod:`benchmarks.table_dataset`).

    .venv/bin/python -m benchmarks.bench_dataset --frames-dir /work/realsize/umd-10k [--genome G.json]
        [--input-size 32 --input-size 46] [--epochs 2] [--threads 1] [--bench-rounds 3] [--work-dir DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.inprocess import results_path
from benchmarks.records import provenance, write_results
from benchmarks.rss_sampler import Sampled, run_sampled
from benchmarks.umd_sized import MANIFEST, disk_bytes

NAME = "dataset"
DATASET = "umd-sized"
AFFNAS = Path(sys.executable).with_name("affnas")
GOAL_RSS_KIB = int(1.5 * 2**20)
"""The goal: a worker's resident memory on the real-size dataset within 1.5 GiB."""


def _env(data_dir: Path) -> dict[str, str]:
    root = str(Path(__file__).resolve().parents[1])
    return {**os.environ, "AFFNAS_DATA_DIR": str(data_dir), "PYTHONPATH": root,
            "AFFNAS_DATABASE_URL": f"sqlite:///{data_dir / 'affnas.sqlite3'}"}


def _checked(what: str, run: Sampled) -> Sampled:
    if run.returncode != 0:
        raise SystemExit(f"{what}: exit status {run.returncode}\n{run.stderr[-3000:]}")
    return run


def _memory(run: Sampled) -> dict[str, Any]:
    return {"peak_kib": run.peak_kib, "peak_sampled_kib": run.peak_sampled_kib(),
            "peak_anon_sampled_kib": int(max((s[2] for s in run.samples), default=0)), "samples": run.samples}


def register(frames_dir: Path, data_dir: Path, interval_s: float) -> dict[str, Any]:
    """``affnas dataset add`` on ``frames_dir``: its time, memory, output and the snapshot it cached."""
    run = _checked("affnas dataset add", run_sampled(
        [str(AFFNAS), "dataset", "add", DATASET, "--kind", "umd", "--path", str(frames_dir)],
        env=_env(data_dir), interval_s=interval_s))
    snapshots = sorted((data_dir / "cache" / "snapshots").glob("*.json"))
    snapshot = json.loads(snapshots[0].read_text(encoding="utf-8")) if snapshots else None
    return {"seconds": run.seconds, "output": json.loads(run.stdout.strip().splitlines()[-1]),
            "snapshot": snapshot, "memory": _memory(run)}


def preprocess(data_dir: Path, input_sizes: list[int], interval_s: float) -> dict[str, Any]:
    command = [sys.executable, "-m", "benchmarks.dataset_steps", "preprocess", "--dataset", DATASET]
    for size in input_sizes:
        command += ["--input-size", str(size)]
    run = _checked("preprocessing", run_sampled(command, env=_env(data_dir), interval_s=interval_s))
    out = json.loads(run.stdout.strip().splitlines()[-1])
    for size in out["sizes"]:
        size["ended_at_s"] = round(size.pop("ended_at") - run.started_at, 3)
    cache = data_dir / "cache"
    pools = {p.name: disk_bytes(p) for p in sorted(cache.iterdir()) if p.is_dir() and p.name != "snapshots"}
    return {"seconds": run.seconds, "sizes": out["sizes"], "cache_bytes": pools, "memory": _memory(run)}


def epochs_of(stderr: str, started_at: float) -> list[dict[str, Any]]:
    """The ``EPOCH`` lines of :mod:`benchmarks.dataset_steps`, times relative to the process's start."""
    from benchmarks.dataset_steps import EPOCH_PREFIX

    epochs = []
    for n, line in enumerate((ln for ln in stderr.splitlines() if ln.startswith(EPOCH_PREFIX)), start=1):
        e = json.loads(line[len(EPOCH_PREFIX):])
        seconds = e["end"] - e["start"]
        epochs.append({"epoch": n, "start_s": round(e["start"] - started_at, 3),
                       "end_s": round(e["end"] - started_at, 3), "seconds": seconds,
                       "cpu_seconds": e["cpu_seconds"], "images": e["images"],
                       "images_per_s": e["images"] / seconds, "images_per_cpu_s": e["images"] / e["cpu_seconds"]})
    return epochs


def growth(samples: list[list[float]], start_s: float, end_s: float) -> dict[str, Any]:
    """Mean VmRSS, RssAnon and RssFile (KiB) of the first and last quarter of ``[start_s, end_s]``, their
    differences, and the first quarter's VmRSS range (the noise a growth is judged against)."""
    quarter = (end_s - start_s) / 4
    first = [s for s in samples if start_s <= s[0] <= start_s + quarter]
    last = [s for s in samples if end_s - quarter <= s[0] <= end_s]
    if not first or not last:
        return {"samples_first": len(first), "samples_last": len(last)}

    def mean(rows: list[list[float]], i: int) -> float:
        return sum(r[i] for r in rows) / len(rows)

    out: dict[str, Any] = {"samples_first": len(first), "samples_last": len(last)}
    for name, i in (("vm_rss", 1), ("rss_anon", 2), ("rss_file", 3)):
        out[f"{name}_first_kib"], out[f"{name}_last_kib"] = mean(first, i), mean(last, i)
        out[f"{name}_growth_kib"] = mean(last, i) - mean(first, i)
    out["vm_rss_first_range_kib"] = [min(r[1] for r in first), max(r[1] for r in first)]
    out["peak_in_span_kib"] = max(s[1] for s in samples if start_s <= s[0] <= end_s)
    return out


def train_cold(frames_dir: Path, data_dir: Path, genome: Path, threads: int, interval_s: float) -> dict[str, Any]:
    """One epoch of ``affnas evaluate`` in a fresh data directory: it decodes the dataset in its own process first,
    as the first child a worker trains on a host does."""
    _checked("affnas dataset add", run_sampled(
        [str(AFFNAS), "dataset", "add", DATASET, "--kind", "umd", "--path", str(frames_dir)], env=_env(data_dir)))
    return train(data_dir, genome, 1, threads, interval_s)


def train(data_dir: Path, genome: Path, epochs: int, threads: int, interval_s: float) -> dict[str, Any]:
    command = [sys.executable, "-m", "benchmarks.dataset_steps", "evaluate", str(genome), "--dataset", DATASET,
               "--epochs", str(epochs), "--threads", str(threads)]
    run = _checked("affnas evaluate", run_sampled(command, env=_env(data_dir), interval_s=interval_s))
    result = json.loads(run.stdout.strip().splitlines()[-1])
    result.pop("checkpoint", None)
    timed = epochs_of(run.stderr, run.started_at)
    span = growth(run.samples, timed[0]["start_s"], timed[-1]["end_s"]) if timed else {}
    return {"seconds": run.seconds, "result": result, "epochs": timed, "span": span, "memory": _memory(run)}


def bench_train(genome: Path, threads: int, seconds: float, batch: int, data_dir: Path) -> dict[str, Any]:
    run = _checked("affnas bench-train", run_sampled(
        [str(AFFNAS), "bench-train", str(genome), "--seconds", str(seconds), "--threads", str(threads),
         "--batch", str(batch)], env=_env(data_dir)))
    return {**json.loads(run.stdout.strip().splitlines()[-1]), "load_average": list(os.getloadavg())}


def dataset_facts(frames_dir: Path) -> dict[str, Any]:
    manifest = frames_dir / MANIFEST
    tools = frames_dir / "tools"
    return {"path": str(frames_dir), "generator": json.loads(manifest.read_text()) if manifest.is_file() else None,
            "frames": sum(1 for _ in tools.glob("*/*_rgb.jpg")),
            "instances": sum(1 for p in tools.iterdir() if p.is_dir()), "disk_bytes": disk_bytes(frames_dir)}


def _genome_path(given: Path | None, work: Path) -> Path:
    if given is not None:
        return given
    from testkit.genomes import CONTRACT_GENOME

    path = work / "genome.json"
    path.write_text(json.dumps(CONTRACT_GENOME), encoding="utf-8")
    return path


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--frames-dir", type=Path, required=True, help="the UMD-layout tree (benchmarks.umd_sized)")
    p.add_argument("--genome", type=Path, default=None, help="genome JSON (default: the CONTRACT §1 example, 46 px)")
    p.add_argument("--input-size", type=int, action="append", default=None,
                   help="preprocess at this size (repeatable; default 32 and the genome's); the genome's is added")
    p.add_argument("--epochs", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--batch", type=int, default=64, help="bench-train's batch (the default recipe's)")
    p.add_argument("--bench-rounds", type=int, default=3)
    p.add_argument("--bench-seconds", type=float, default=10.0)
    p.add_argument("--no-cold", dest="cold", action="store_false",
                   help="skip the last step: one epoch of affnas evaluate on a cold cache (it decodes the dataset)")
    p.add_argument("--interval", type=float, default=0.5, help="seconds between memory samples")
    p.add_argument("--work-dir", type=Path, default=None, help="scratch data directory (default: a temporary one)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if not (args.frames_dir / "tools").is_dir():
        p.error(f"--frames-dir: {args.frames_dir} has no tools/ directory (expected UMD's layout)")
    if args.work_dir is not None and args.work_dir.exists() and any(args.work_dir.iterdir()):
        p.error(f"--work-dir: {args.work_dir} is not empty (the benchmark needs a fresh data directory)")
    if min(args.epochs, args.threads, args.bench_rounds) < 1:
        p.error("--epochs, --threads, --bench-rounds: at least 1")
    return args


def run(args: argparse.Namespace, work: Path) -> Path:
    out = results_path(args.out, NAME)
    genome = _genome_path(args.genome, work)
    genome_size = int(json.loads(genome.read_text())["input_size"])
    sizes = list(dict.fromkeys([*(args.input_size or [32]), genome_size]))
    data_dir = work / "data"
    record: dict[str, Any] = provenance(NAME, ["python", "-m", "benchmarks.bench_dataset"])
    record["settings"] = {"genome": json.loads(genome.read_text()), "input_sizes": sizes, "epochs": args.epochs,
                          "threads": args.threads, "batch": args.batch, "bench_rounds": args.bench_rounds,
                          "bench_seconds": args.bench_seconds, "interval_s": args.interval,
                          "nice": os.nice(0), "goal_rss_kib": GOAL_RSS_KIB, "cold": args.cold}
    record["dataset"] = dataset_facts(args.frames_dir)
    start = time.perf_counter()
    steps: tuple[tuple[str, Callable[[], dict[str, Any]]], ...] = (
        ("registration", lambda: register(args.frames_dir.resolve(), data_dir, args.interval)),
        ("preprocessing", lambda: preprocess(data_dir, sizes, args.interval)),
        ("training", lambda: train(data_dir, genome, args.epochs, args.threads, args.interval)),
    )
    if args.cold:
        steps += (("training_cold", lambda: train_cold(args.frames_dir.resolve(), work / "cold", genome, args.threads,
                                                        args.interval)),)

    def bench() -> dict[str, Any]:
        return bench_train(genome, args.threads, args.bench_seconds, args.batch, data_dir)

    for key, step in steps:
        if key == "training":  # one round of the bare loop before the training, the rest after it
            record["bench_train"] = [bench()]
        print(f"{key} ...", file=sys.stderr, flush=True)
        record[key] = {**step(), "load_average_after": list(os.getloadavg())}
        record["wall_s"] = time.perf_counter() - start
        write_results(out, record)
    for _ in range(args.bench_rounds - 1):
        record["bench_train"].append(bench())
    record["load_average_at_end"] = list(os.getloadavg())
    record["wall_s"], record["finished"] = time.perf_counter() - start, True
    write_results(out, record)
    return out


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    work = args.work_dir or Path(tempfile.mkdtemp(prefix="bench-dataset-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        out = run(args, work)
    finally:
        if args.work_dir is None:
            shutil.rmtree(work, ignore_errors=True)
    from benchmarks.table_dataset import dataset_rows

    print("\n".join(dataset_rows(json.loads(out.read_text(encoding="utf-8")))))
    print(f"written {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
