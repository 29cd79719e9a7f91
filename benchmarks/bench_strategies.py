"""Search strategies at equal training budget on ``synthetic``: which finds the better network?

Run from the repository root::

    .venv/bin/python -m benchmarks.bench_strategies [--seeds 3] [--generations 5] [--children 4] [--epochs 3]

Each configuration (evolution with ``step`` and with ``resample`` mutations, aging, random)
runs as a real search through the planner (the same code the service runs: proposal,
rejection, dedup, generation barrier) on a SQLite store of its own, thresholds ×0.5 and ×2,
for every seed; children are trained for real by the worker's training function
(``worker.training.evaluate``, one thread), in-process instead of through RQ. Every
configuration trains the same number of children for the same epochs (equal budget up to
early stopping and cached children, which cost nothing); the budget actually spent, images ×
epochs, is reported.

A lucky validation score must not win: each run's best genome is then trained again from
scratch with one fixed recipe (``--retrain-epochs``, seed 0) and that validation accuracy is
what is compared, mean ± sd over seeds. Also reported: the budget at which each configuration's
best-so-far penalty first reaches the default's (evolution, step) final best penalty of the
same seed and threshold, when it does. Two searches run at a time (``--processes``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from functools import partial
from pathlib import Path
from typing import Any

CONFIGS: dict[str, dict[str, Any]] = {
    "evolution/step": {"strategy": "evolution", "mutation": "step"},
    "evolution/resample": {"strategy": "evolution", "mutation": "resample"},
    "aging/resample": {"strategy": "aging", "mutation": "resample", "population": 6, "sample_size": 3},
    "random": {"strategy": "random"},
    "evolution/halving": {"strategy": "evolution", "mutation": "step", "fidelity": "halving", "eta": 2},
    "evolution/halving+inherit": {"strategy": "evolution", "mutation": "step", "fidelity": "halving", "eta": 2,
                                  "inherit": True},
    "evolution/halving+inherit@40%": {"strategy": "evolution", "mutation": "step", "fidelity": "halving", "eta": 2,
                                      "inherit": True, "budget": 0.4},
    "evolution/resample/halving+inherit": {"strategy": "evolution", "mutation": "resample", "fidelity": "halving",
                                           "eta": 2, "inherit": True},
}
"""Configurations by name. A halving configuration runs as many generations as give it the full-fidelity
configurations' budget (or the share ``budget`` of it, rounded down), since each of its generations costs less."""
MULTIPLIERS = (0.5, 2.0)


def generations_for(config: dict[str, Any], generations: int, children: int, epochs: int) -> int:
    """Generations that spend (at most) ``budget`` × the full-fidelity budget of ``generations`` × ``children`` ×
    ``epochs``: a halving generation trains every child the first rung, then fewer children each rung."""
    from search_space.fidelity import DEFAULT_ETA, rung_epochs, survivors

    share = float(config.get("budget", 1.0))
    per_generation = children * epochs
    if config.get("fidelity") == "halving":
        eta = int(config.get("eta", DEFAULT_ETA))
        alive, before, per_generation = children, 0, 0
        for rung in rung_epochs(epochs, children, eta):
            per_generation += alive * (rung - before)
            alive, before = survivors(alive, eta), rung
    return max(1, int(share * generations * children * epochs / per_generation))


def run_search(config: str, seed: int, args: dict[str, Any], work: str) -> dict[str, Any]:
    """One search of ``config`` and ``seed`` through the planner, children trained for real; its runs' figures."""
    import torch

    torch.set_num_threads(1)
    from sqlalchemy import select

    from core import planner
    from core.catalog import BUILTIN
    from core.db.migrate import upgrade
    from core.db.models import Candidate, Run
    from core.db.session import session_factory_for
    from core.jobs import JobKind
    from core.orchestrator import in_transaction
    from core.recipe import Recipe
    from core.settings import Settings
    from core.states import CandidateStatus
    from search_space.devices import STM32F746G_DISCO
    from search_space.genome import Genome
    from server.schemas.searches import SearchRequest
    from server.store import Store
    from worker.trainer import TorchTrainer
    from worker.training import evaluate

    data = Path(work) / f"{config.replace('/', '-')}-{seed}"
    settings = Settings(data_dir=data, database_url=f"sqlite:///{data / 'bench.sqlite3'}", redis_url="redis://unused")
    data.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url)
    store = Store(session_factory_for(settings))
    factory = store.session_factory
    team, _ = store.create_team("bench")
    fields = {k: v for k, v in CONFIGS[config].items() if k != "budget"}
    generations = generations_for(CONFIGS[config], args["generations"], args["children"], args["epochs"])
    request = SearchRequest(dataset="synthetic", flops_multipliers=list(MULTIPLIERS), generations=generations,
                            children=args["children"], epochs=args["epochs"], seed=seed, **fields)
    search_id = store.create_search(team.id, request, BUILTIN["synthetic"], STM32F746G_DISCO, request.resolved_space())
    cache = Path(work) / "cache"  # the preprocessed dataset, shared by every search
    trainer = TorchTrainer(cache_dir=cache, threads=1)  # the worker's: rungs resume, children inherit
    started = time.perf_counter()
    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    while jobs:
        job = jobs.pop(0)
        if job.kind is not JobKind.TRAIN:
            continue  # final trainings are not part of the comparison
        task = in_transaction(factory, partial(planner.claim, job=job, worker="bench"))
        assert task is not None
        result = trainer.train_child(task, lambda epoch, loss: None, lambda: False)
        jobs += in_transaction(factory, partial(planner.finish, job=job, outcome=result))
    search_seconds = time.perf_counter() - started
    retrain = Recipe(epochs=args["retrain_epochs"], seed=0, patience=args["retrain_epochs"])
    runs = []
    with factory() as session:
        for run in session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.multiplier)):
            children = session.scalars(select(Candidate).where(
                Candidate.run_id == run.id, Candidate.slot.is_not(None)).order_by(
                Candidate.generation, Candidate.slot)).all()
            curve, spent, best = [], 0, float("inf")
            for c in children:
                if c.status == CandidateStatus.SUCCEEDED:
                    spent += c.images_trained or 0
                if c.penalty is not None and c.fully_trained:  # a lower rung's penalty is not the recipe's
                    best = min(best, c.penalty)
                curve.append((spent, best))
            best_row = session.get(Candidate, run.best_candidate_id) if run.best_candidate_id else None
            entry: dict[str, Any] = {"multiplier": run.multiplier, "status": str(run.status), "budget": spent,
                                     "curve": curve, "children": len(children), "generations": generations}
            if best_row is not None:
                genome = Genome.from_dict(best_row.genome)
                again = evaluate(genome, BUILTIN["synthetic"], retrain, cache_dir=cache, threads=1)
                entry |= {"best": best_row.canonical, "best_mflops": best_row.flops / 1e6,
                          "search_penalty": best_row.penalty, "search_val_mean": best_row.val_acc_mean,
                          "retrained_val": again.val_accuracy.model_dump()}
            runs.append(entry)
    return {"config": config, "seed": seed, "seconds": search_seconds, "runs": runs}


def _reach(curve: list[tuple[int, float]], target: float) -> int | None:
    """The budget at which the best-so-far penalty first reaches ``target``."""
    return next((spent for spent, best in curve if best <= target + 1e-12), None)


def _mean_sd(values: list[float]) -> str:
    if not values:
        return "-"
    return f"{statistics.mean(values):.3f} ± {statistics.stdev(values) if len(values) > 1 else 0.0:.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--generations", type=int, default=5)
    parser.add_argument("--children", type=int, default=4)
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--retrain-epochs", type=int, default=10)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--out", type=Path, help="also write the raw results (JSON) here")
    ns = parser.parse_args()
    args = {"generations": ns.generations, "children": ns.children, "epochs": ns.epochs,
            "retrain_epochs": ns.retrain_epochs}
    print("Search strategies at equal budget on synthetic (in-process planner, real training, one thread each)")
    print(f"  machine: {platform.platform()}, {os.cpu_count()} CPUs, python {platform.python_version()}")
    print(f"  thresholds x{' x'.join(str(m) for m in MULTIPLIERS)} of 13.4 MFlops; {ns.generations} generations x "
          f"{ns.children} children x {ns.epochs} epochs per run; seeds 0..{ns.seeds - 1}; best of each run "
          f"retrained {ns.retrain_epochs} epochs, seed 0; {ns.processes} searches at a time")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="affnas-bench-strategies-") as work:
        # the dataset's cache is built once before the searches share it
        run_search_args = [(config, seed, args, work) for seed in range(ns.seeds) for config in ns.configs]
        with ProcessPoolExecutor(max_workers=ns.processes) as pool:
            futures = [pool.submit(run_search, *a) for a in run_search_args]
            results = []
            for future in as_completed(futures):
                results.append(future.result())
                r = results[-1]
                print(f"  {len(results)}/{len(futures)} {r['config']} seed {r['seed']}: {r['seconds']:.0f} s; "
                      + ", ".join(f"x{run['multiplier']:g} best {run.get('best', '-')}" for run in r["runs"]),
                      flush=True)
    wall = time.perf_counter() - started
    if ns.out:
        ns.out.write_text(json.dumps(results, indent=1))
    default = {(r["seed"], run["multiplier"]): run for r in results if r["config"] == "evolution/step"
               for run in r["runs"]}
    print(f"\n{len(results)} searches in {wall:.0f} s")
    print("  config               mult  retrained val mean   retrained val grasp  search val mean   budget (img x ep)"
          "   best MFlops   reached the default's best (seeds; budget)")
    summary: dict[str, Any] = {}
    for config in ns.configs:
        for m in MULTIPLIERS:
            runs = [(r["seed"], run) for r in results if r["config"] == config for run in r["runs"]
                    if run["multiplier"] == m and "retrained_val" in run]
            means = [run["retrained_val"]["mean"] for _, run in runs if run["retrained_val"]["mean"] is not None]
            grasps = [run["retrained_val"]["grasp"] for _, run in runs if run["retrained_val"]["grasp"] is not None]
            searched = [run["search_val_mean"] for _, run in runs if run["search_val_mean"] is not None]
            budgets = [run["budget"] for _, run in runs]
            mflops = [run["best_mflops"] for _, run in runs]
            reached = []
            for seed, run in runs:
                target = default.get((seed, m))
                if target is not None and target.get("search_penalty") is not None:
                    reached.append(_reach([tuple(p) for p in run["curve"]], target["search_penalty"]))
            got = [b for b in reached if b is not None]
            summary[f"{config} x{m}"] = {"retrained_val_mean": means, "retrained_val_grasp": grasps,
                                         "search_val_mean": searched, "budget": budgets, "best_mflops": mflops,
                                         "budget_to_default_best": reached}
            print(f"  {config:20s} {m:4g}  {_mean_sd(means):18s} {_mean_sd(grasps):20s} {_mean_sd(searched):17s} "
                  f"{statistics.mean(budgets) if budgets else 0:17,.0f}   {_mean_sd(mflops):12s} "
                  f"{len(got)}/{len(reached)}; {statistics.mean(got) if got else float('nan'):,.0f}")
    print(json.dumps({"benchmark": "strategies", "args": vars(ns) | {"out": str(ns.out)}, "wall_s": wall,
                      "summary": summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
