"""How well the zero-cost proxies rank this space's networks: their rank correlation with trained accuracy.

What it does: draws ``--genomes`` distinct uniform genomes of the default space whose Flops lie
in a threshold band (``--band 0.5 4``: ×0.5 to ×4 of the base Flops,
:func:`search_space.devices.flops_threshold`), scores each untrained network's proxies
(:func:`worker.proxies.timed_scores`, as the worker does before a child trains, timed), then trains
it exactly as a search trains a child (:func:`worker.training.evaluate`: the default recipe with
``--epochs`` epochs, on the built-in synthetic dataset, one torch thread) and records its
validation accuracy (mean per class, best epoch). The results file
(``benchmarks/results/proxies-<UTC>.json``) is rewritten after every genome; the table
(``python -m benchmarks.tables``, :mod:`benchmarks.table_proxies`) gives Spearman ρ and Kendall τ
of each proxy, and of Flops and parameters as baselines, with the trained accuracy, and their
bootstrap 95 % intervals (:func:`correlations`).

    .venv/bin/python -m benchmarks.bench_proxies [--genomes 40] [--epochs 2] [--band 0.5 4] [--processes 2]
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.inprocess import dataset_arguments, dataset_spec, results_path
from benchmarks.records import provenance, write_results
from search_space.cost import genome_cost
from search_space.devices import flops_threshold
from search_space.genome import Genome
from search_space.space import DEFAULT_SPACE, random_genome

NAME = "proxies"
SCORES: tuple[str, ...] = ("synflow", "naswot", "flops", "params")
"""The scores ranked against the trained accuracy: the two proxies, then the two cost baselines."""
TARGET = "val_accuracy_mean"
BOOTSTRAP = 1000
BOOTSTRAP_SEED = 0
MAX_DRAWS = 1_000_000


def sample_band(n: int, low_flops: int, high_flops: int, seed: int, max_draws: int = MAX_DRAWS) -> list[Genome]:
    """``n`` distinct uniform draws of the default space with ``low_flops <= Flops <= high_flops``, in draw order
    (``ValueError`` after ``max_draws`` draws without them)."""
    rng, found, seen = random.Random(seed), [], set()
    for _ in range(max_draws):
        genome = random_genome(rng, DEFAULT_SPACE)
        if genome.hash() not in seen and low_flops <= genome_cost(genome).flops <= high_flops:
            seen.add(genome.hash())
            found.append(genome)
            if len(found) == n:
                return found
    raise ValueError(f"genomes: only {len(found)} of {n} drawn in {max_draws} draws lie in [{low_flops}, "
                     f"{high_flops}] Flops")


def _ranks(values: np.ndarray) -> np.ndarray:
    """1-based ranks, tied values sharing their average rank (``scipy.stats.rankdata``'s default)."""
    _, inverse, counts = np.unique(values, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    return ((ends - counts + 1 + ends) / 2)[inverse]


def _rank_pair(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Spearman ρ (Pearson's r of the average ranks) and Kendall's tau-b, as ``scipy.stats`` defines them, in numpy
    (the bootstrap calls this thousands of times)."""
    rho = float(np.corrcoef(_ranks(x), _ranks(y))[0, 1])
    upper = np.triu_indices(len(x), 1)
    dx, dy = np.sign(np.subtract.outer(x, x))[upper], np.sign(np.subtract.outer(y, y))[upper]
    pairs = len(dx)
    tau = float((dx * dy).sum() / np.sqrt((pairs - (dx == 0).sum()) * (pairs - (dy == 0).sum())))
    return rho, tau


def spearman(rows: list[dict[str, Any]], a: str, b: str) -> float | None:
    """Spearman ρ of ``row[a]`` with ``row[b]`` over the rows that have both (``None``: fewer than 3, or all tied)."""
    pairs = [(float(r[a]), float(r[b])) for r in rows if r.get(a) is not None and r.get(b) is not None]
    if len(pairs) < 3:
        return None
    x, y = (np.array(v) for v in zip(*pairs, strict=True))
    return None if np.ptp(x) == 0 or np.ptp(y) == 0 else _rank_pair(x, y)[0]


def correlations(rows: list[dict[str, Any]], score: str, bootstrap: int = BOOTSTRAP,
                 seed: int = BOOTSTRAP_SEED) -> dict[str, Any] | None:
    """Spearman ρ and Kendall τ (tau-b) of ``row[score]`` with ``row[TARGET]`` over the rows that have both, and
    the 2.5th and 97.5th percentiles of each over ``bootstrap`` resamples of those rows (a resample whose scores or
    accuracies are all tied is left out); ``None`` with fewer than 3 such rows, or when all scores or all accuracies
    are tied (no ranking to correlate)."""
    pairs = [(float(r[score]), float(r[TARGET])) for r in rows if r.get(score) is not None
             and r.get(TARGET) is not None]
    if len(pairs) < 3:
        return None
    x, y = (np.array(v) for v in zip(*pairs, strict=True))
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    rho, tau = _rank_pair(x, y)
    rng = np.random.default_rng(seed)
    rhos, taus = [], []
    for _ in range(bootstrap):
        pick = rng.integers(0, len(x), len(x))
        if np.ptp(x[pick]) == 0 or np.ptp(y[pick]) == 0:
            continue
        r, t = _rank_pair(x[pick], y[pick])
        rhos.append(r)
        taus.append(t)
    return {"n": len(pairs), "spearman": rho, "kendall": tau,
            "spearman_95": [float(np.percentile(rhos, 2.5)), float(np.percentile(rhos, 97.5))],
            "kendall_95": [float(np.percentile(taus, 2.5)), float(np.percentile(taus, 97.5))]}


def measure(index: int, genome_json: str, spec: Any, epochs: int, cache_dir: str) -> dict[str, Any]:
    """One genome: its costs, proxies (and their ms) and the validation accuracy of its training (one thread)."""
    import torch

    from core.recipe import DEFAULT_RECIPE, Recipe
    from worker.proxies import timed_scores
    from worker.training import evaluate, prepared_splits

    torch.set_num_threads(1)
    genome = Genome.from_json(genome_json)
    recipe = Recipe.model_validate(DEFAULT_RECIPE.model_dump() | {"epochs": epochs})
    _, train, _ = prepared_splits(spec, genome.input_size, Path(cache_dir), recipe.seed, recipe.val_fraction)
    scores, ms = timed_scores(genome, train, recipe.seed)
    result = evaluate(genome, spec, recipe, cache_dir=Path(cache_dir), threads=1)
    cost = genome_cost(genome)
    return {"index": index, "genome": genome.canonical(), "flops": cost.flops, "params": cost.params, **scores,
            "proxy_ms": ms, TARGET: result.val_accuracy.mean, "val_loss": result.val_loss,
            "epochs_run": result.epochs_run, "train_seconds": result.train_seconds}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--genomes", type=int, default=40)
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--band", type=float, nargs=2, default=[0.5, 4.0], metavar=("LOW", "HIGH"),
                        help="the Flops band, as multipliers of the base Flops")
    parser.add_argument("--seed", type=int, default=0, help="seed of the genomes' draws")
    parser.add_argument("--processes", type=int, default=2, help="genomes trained at a time (one thread each)")
    parser.add_argument("--out", type=Path, help=f"the results file (default: benchmarks/results/{NAME}-<UTC>.json)")
    dataset_arguments(parser)
    args = parser.parse_args(argv)
    if args.genomes < 3 or args.epochs < 1 or args.processes < 1:
        parser.error("--genomes must be at least 3, --epochs and --processes at least 1")
    low, high = (flops_threshold(m) for m in args.band)
    genomes = sample_band(args.genomes, low, high, args.seed)
    spec = dataset_spec(args.images)
    out = results_path(args.out, NAME)
    record: dict[str, Any] = {
        **provenance(NAME, [sys.executable, "-m", "benchmarks.bench_proxies"]),
        "settings": {"genomes": args.genomes, "epochs": args.epochs, "band": args.band, "flops_band": [low, high],
                     "seed": args.seed, "dataset": spec.to_dict(), "processes": args.processes, "threads": 1},
        "genomes": [], "finished": False}
    print(f"proxies: {args.genomes} genomes in [{low:,}, {high:,}] Flops × {args.epochs} epochs; results: {out}")
    write_results(out, record)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="affnas-bench-proxies-") as cache, \
            ProcessPoolExecutor(max_workers=args.processes) as pool:
        futures = [pool.submit(measure, i, g.to_json(), spec, args.epochs, cache) for i, g in enumerate(genomes)]
        for future in futures:  # in draw order, so that a stopped run keeps a prefix of the draws
            row = future.result()
            record["genomes"].append(row)
            record["wall_s"] = time.perf_counter() - started
            write_results(out, record)
            print(f"  {len(record['genomes'])}/{args.genomes} {row['flops'] / 1e6:.1f} MFlops acc {row[TARGET]} "
                  f"synflow {row['synflow']} naswot {row['naswot']} ({row['proxy_ms']} ms)", flush=True)
    record["finished"] = True
    write_results(out, record)
    print(f"{len(genomes)} genomes in {record['wall_s']:.0f} s; tables: python -m benchmarks.tables")
    return 0


if __name__ == "__main__":
    sys.exit(main())
