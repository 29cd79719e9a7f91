"""The worker's training step (``affnas bench-train``) against a bare PyTorch loop, alternating.

Both sides train the same network (channels_last) on the same batch size with the same
number of threads, each round in a fresh process, for ``--seconds`` each, alternating
``--rounds`` times (the order flips every round). Throughput is reported per wall-clock
second and per second of the process's own CPU time; on a shared host the latter is the
fair comparison (other processes steal wall time, not CPU time). The bare loop is the
textbook one: Adam, ``zero_grad``, forward, cross-entropy, backward, step on one
pre-built random batch. Then the data pipeline's
share of a real epoch (the worker's ``TensorData.batch`` gathers on the synthetic
dataset at the genome's input size) is measured in-process.

    .venv/bin/python benchmarks/bench_train.py [--genome G.json] [--batch 64] [--threads 1]
                                               [--rounds 5] [--seconds 4]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
AFFNAS = Path(sys.executable).with_name("affnas")

def bare_loop(genome_path: str, seconds: float, threads: int, batch: int) -> dict[str, float]:
    """Wall and CPU-time images/s of a bare PyTorch training loop (runs in its own process)."""
    import torch
    import torch.nn.functional as F

    from search_space.build import build_model
    from search_space.genome import Genome

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    genome = Genome.from_dict(json.loads(Path(genome_path).read_text()))
    model = build_model(genome, channels_last=True)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    s, m = genome.input_size, -(-genome.input_size // 2)
    x = torch.rand(batch, 3, s, s).contiguous(memory_format=torch.channels_last)
    y = torch.randint(0, 3, (batch, m, m))
    model.train()

    def step() -> None:
        opt.zero_grad()
        F.cross_entropy(model(x), y).backward()
        opt.step()

    for _ in range(3):
        step()
    steps, start, cpu_start = 0, time.perf_counter(), time.process_time()
    while True:
        step()
        steps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            cpu = time.process_time() - cpu_start
            return {"images_per_s": steps * batch / elapsed, "images_per_cpu_s": steps * batch / cpu}


def _run_worker_bench(genome_path: str, seconds: float, threads: int, batch: int) -> dict[str, float]:
    cmd = [str(AFFNAS), "bench-train", genome_path, "--seconds", str(seconds), "--threads", str(threads),
           "--batch", str(batch)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT).stdout
    result = json.loads(out)
    return {"images_per_s": float(result["images_per_s"]), "images_per_cpu_s": float(result["images_per_cpu_s"])}


def _run_bare(genome_path: str, seconds: float, threads: int, batch: int) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--bare-once", "--genome", genome_path, "--seconds", str(seconds),
           "--threads", str(threads), "--batch", str(batch)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=ROOT).stdout
    return dict(json.loads(out))


def data_pipeline_share(genome_path: str, threads: int, batch: int, epochs: int = 2) -> dict[str, float]:
    """Share of a real training epoch spent gathering batches (synthetic dataset, default size)."""
    import torch

    from core.datasets.catalog import DatasetSpec
    from search_space.build import build_model
    from search_space.genome import Genome
    from worker.datasets import load_splits
    from worker.training import TensorData, make_optimizer, make_train_step, train_epoch

    torch.set_num_threads(threads)
    genome = Genome.from_dict(json.loads(Path(genome_path).read_text()))
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        splits = load_splits(DatasetSpec("synthetic", "synthetic"), genome.input_size, cache_dir=Path(cache))
        decode_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        load_splits(DatasetSpec("synthetic", "synthetic"), genome.input_size, cache_dir=Path(cache))
        cached_load_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        train = TensorData(splits.train)
        tensor_seconds = time.perf_counter() - t0
    model = build_model(genome)
    step = make_train_step(model, make_optimizer(model, 1e-3))
    gen = torch.Generator().manual_seed(0)
    epoch_seconds = []
    for _ in range(epochs):
        t0 = time.perf_counter()
        train_epoch(step, train, batch, gen)
        epoch_seconds.append(time.perf_counter() - t0)
    n_batches = len(train) // batch
    gather = []
    for _ in range(epochs):
        t0 = time.perf_counter()
        order = torch.randperm(len(train), generator=gen)
        for b in range(n_batches):
            train.batch(order[b * batch : (b + 1) * batch])
        gather.append(time.perf_counter() - t0)
    epoch = statistics.median(epoch_seconds)
    return {
        "n_train": len(train),
        "epoch_seconds": epoch,
        "gather_seconds_per_epoch": statistics.median(gather),
        "data_share_of_epoch": statistics.median(gather) / epoch,
        "decode_seconds_cold_cache": decode_seconds,
        "load_seconds_warm_cache": cached_load_seconds,
        "tensor_build_seconds": tensor_seconds,
        "tensor_build_share_of_10_epochs": tensor_seconds / (10 * epoch + tensor_seconds),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--genome", default=None, help="genome JSON (default: the CONTRACT §1 example)")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--seconds", type=float, default=4.0)
    p.add_argument("--bare-once", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.bare_once:
        print(json.dumps(bare_loop(args.genome, args.seconds, args.threads, args.batch)))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        genome_path = args.genome or str(Path(tmp) / "genome.json")
        if args.genome is None:
            from testkit.genomes import CONTRACT_GENOME

            Path(genome_path).write_text(json.dumps(CONTRACT_GENOME))
        worker: list[dict[str, float]] = []
        bare: list[dict[str, float]] = []
        for r in range(args.rounds):
            first, second = (_run_worker_bench, _run_bare) if r % 2 == 0 else (_run_bare, _run_worker_bench)
            results = {f: f(genome_path, args.seconds, args.threads, args.batch) for f in (first, second)}
            worker.append(results[_run_worker_bench])
            bare.append(results[_run_bare])
            print(f"round {r + 1}: affnas bench-train {worker[-1]['images_per_s']:.1f} img/s "
                  f"({worker[-1]['images_per_cpu_s']:.1f} per CPU s), bare loop {bare[-1]['images_per_s']:.1f} "
                  f"img/s ({bare[-1]['images_per_cpu_s']:.1f} per CPU s)", file=sys.stderr)
        pipeline = data_pipeline_share(genome_path, args.threads, args.batch)
        genome = json.loads(Path(genome_path).read_text())

    def median(rows: list[dict[str, float]], key: str) -> float:
        return statistics.median(row[key] for row in rows)

    ratios = {key: [w[key] / b[key] for w, b in zip(worker, bare, strict=True)]
              for key in ("images_per_s", "images_per_cpu_s")}
    report = {
        "genome": genome,
        "batch": args.batch,
        "threads": args.threads,
        "rounds": args.rounds,
        "seconds_per_side_per_round": args.seconds,
        "order": "alternating: odd rounds worker first, even rounds bare first; each side in a fresh process",
        "load_average_1min": os.getloadavg()[0],
        "worker_images_per_s": median(worker, "images_per_s"),
        "bare_images_per_s": median(bare, "images_per_s"),
        "worker_images_per_cpu_s": median(worker, "images_per_cpu_s"),
        "bare_images_per_cpu_s": median(bare, "images_per_cpu_s"),
        "ratio_median_of_rounds_wall": statistics.median(ratios["images_per_s"]),
        "ratio_median_of_rounds_cpu": statistics.median(ratios["images_per_cpu_s"]),
        "per_round": {"worker": worker, "bare": bare},
        "data_pipeline": pipeline,
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
