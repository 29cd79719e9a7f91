"""``affnas bench-train``: the throughput of the worker's own training step on random data."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import torch

from core.recipe import DEFAULT_RECIPE
from search_space.build import build_model
from search_space.genome import Genome
from search_space.resolve import mask_size_for
from worker.training import make_optimizer, make_train_step

WARMUP_STEPS = 3


@dataclass(frozen=True)
class BenchResult:
    images_per_s: float
    """Wall-clock throughput."""
    images_per_cpu_s: float
    """Throughput per second of this process's CPU time (robust to other load on the host)."""
    steps: int
    seconds: float
    cpu_seconds: float
    batch: int
    threads: int
    input_size: int
    genome_hash: str

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def bench_train(genome: Genome, *, seconds: float, threads: int, batch: int, seed: int = 0) -> BenchResult:
    """Run :func:`worker.training.make_train_step` on random NCHW channels_last batches for about ``seconds``."""
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    model = build_model(genome, channels_last=True)
    step = make_train_step(model, make_optimizer(model, DEFAULT_RECIPE.lr))
    s, m = genome.input_size, mask_size_for(genome.input_size)
    x = torch.rand(batch, 3, s, s).mul_(2).sub_(1).contiguous(memory_format=torch.channels_last)
    y = torch.randint(0, 3, (batch, m, m))
    model.train()
    for _ in range(WARMUP_STEPS):
        step(x, y)
    steps, start, cpu_start = 0, time.perf_counter(), time.process_time()
    while True:
        step(x, y)
        steps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            break
    cpu = time.process_time() - cpu_start
    return BenchResult(
        images_per_s=steps * batch / elapsed, images_per_cpu_s=steps * batch / cpu, steps=steps, seconds=elapsed,
        cpu_seconds=cpu, batch=batch, threads=threads, input_size=s, genome_hash=genome.hash(),
    )
