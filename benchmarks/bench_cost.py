"""The cost options at equal budget on ``synthetic``: which configuration reaches the default's quality soonest?

Run from the repository root (BENCHMARKS.md's "cost" table)::

    .venv/bin/python -m benchmarks.bench_cost --seeds 5 --generations 4 --children 4 --epochs 2 \\
        --retrain-epochs 8 --processes 2

Every configuration of :data:`CONFIGS` runs, for every seed, thresholds ×0.5, ×2 and ×4 (:data:`MULTIPLIERS`):

- the affnas ones as real searches through the planner (:mod:`benchmarks.inprocess`: proposal, rejection, dedup,
  barrier as the service runs them; :func:`~benchmarks.inprocess.drive` beats each epoch, so pruning acts as under
  a worker) on a SQLite store of their own, ``--generations`` × ``--children`` ×
  ``--epochs`` per run, their children trained for real by the worker's trainer on one thread; a configuration is
  the request fields it sets (the default evolution sets none; ``predictor``, ``start``, ``prune``,
  ``warm_start`` and their combinations), so it runs unchanged as those options change. A configuration with a
  ``prior`` first runs that configuration's search (same settings, seed + :data:`PRIOR_SEED`) on the same store,
  by the same team: the warm-started search is the team's second search on the dataset;
- ``tpe``, the peer baseline (:mod:`benchmarks.cost_tpe`): Optuna's TPE sampler over the same space, under each run's
  own limits (the default search's, read from its store: thresholds, device memories, precision, constraints),
  training each feasible proposal with the worker's :func:`worker.training.evaluate` (what ``affnas evaluate`` runs)
  and the default search's recipe, until it has trained as many networks as an affnas run plans
  (generations × children, at the same epochs).

**The budget** counts every image × epoch the run's children trained, inherited and pruned training included, and
nothing of final trainings or this benchmark's retraining (:mod:`benchmarks.cost_measures`); ``planned`` is
generations × children × epochs × training crops, the default configuration's. A warm-started search's own budget is
what is compared; its earlier search's is recorded beside it (``prior``).

**Scored on the test split.** At each checkpoint (``--shares`` of the planned budget, then the run's end) the network
the run held (its best so far by the search's penalty) is retrained from scratch with one recipe
(:func:`benchmarks.bench_strategies.retrain_and_score`: ``--retrain-epochs``, seed 0) and scored on the dataset's
test split, which no search decision saw; each distinct network once per search. The run's end gives the retrained
accuracy reached; the first checkpoint at or above the default's final retrained test mean (same seed and threshold)
gives the budget at which it reached the default's quality (:func:`benchmarks.cost_measures.reach`). The
predictor's Kendall τ and the proxies' Spearman ρ are read from the store (what the predictor said of each child
before it trained, the proxies stored with it, the validation accuracy it trained to).

Raw results: ``benchmarks/results/cost-<UTC time>.json``, rewritten after every finished search;
``python -m benchmarks.tables`` makes the table (:mod:`benchmarks.table_cost`).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.inprocess import (
    dataset_arguments,
    dataset_spec,
    drive,
    open_store,
    results_path,
    run_searches,
    search_arguments,
)
from benchmarks.records import provenance


@dataclass(frozen=True, slots=True)
class Config:
    """A configuration: the request fields it sets, the configuration whose search runs first on the same store
    (``prior``), or the peer baseline it is (``peer``)."""

    fields: dict[str, Any] = field(default_factory=dict)
    prior: str | None = None
    peer: str | None = None


DEFAULT = "default"
CONFIGS: dict[str, Config] = {
    DEFAULT: Config(),
    "random": Config({"strategy": "random"}),
    "tpe": Config(peer="tpe"),
    "predictor": Config({"predictor": True}),
    "sampled": Config({"start": "sampled"}),
    "prune": Config({"prune": True}),
    "warm": Config({"warm_start": True}, prior=DEFAULT),
    "predictor+sampled": Config({"predictor": True, "start": "sampled"}),
    "predictor+sampled+prune": Config({"predictor": True, "start": "sampled", "prune": True}),
    "predictor+sampled+prune+warm": Config({"predictor": True, "start": "sampled", "prune": True,
                                            "warm_start": True}, prior=DEFAULT),
    "predictor+prune+warm after random": Config({"predictor": True, "prune": True, "warm_start": True},
                                                prior="random"),
}
"""Configurations by name, in the order they run and are tabled; adding one is one line. The last is the team's
second search after a random one: its predictor is fitted on the earlier search's children from its first
generation, and its evolution starts from the earlier search's best."""
MULTIPLIERS = (0.5, 2.0, 4.0)
SHARES = (0.125, 0.25, 0.5)
"""Checkpoints: shares of the planned budget at which the held network is retrained (the run's end is one too)."""
PRIOR_SEED = 1000
"""The earlier search of a warm-started one runs with seed + this: another search, not a copy of the default's of the
same seed (whose results the warm-started one would otherwise take from the dedup cache for nothing)."""
TPE_PROPOSALS = 50
"""The TPE baseline asks at most this many proposals per network it is to train."""


def request_for(fields: dict[str, Any], seed: int, args: dict[str, Any], dataset: str) -> Any:
    """The search request of a configuration's ``fields`` for ``seed`` and the benchmark's settings."""
    from server.schemas.searches import SearchRequest

    return SearchRequest(dataset=dataset, flops_multipliers=list(args["multipliers"]), generations=args["generations"],
                         children=args["children"], epochs=args["epochs"], seed=seed, **fields)


def _create(store: Any, team_id: int, request: Any, spec: Any) -> int:
    from core.orchestrator import create_search
    from search_space.devices import STM32F746G_DISCO
    from server.submission import new_search

    return create_search(store.session_factory, new_search(team_id, request, spec, STM32F746G_DISCO,
                                                           request.resolved_space()))


def planned_budget(args: dict[str, Any], spec: Any, recipe: Any, cache: Path) -> int:
    """Generations × children × epochs × training crops: what a default run plans to spend."""
    from search_space.space import DEFAULT_SPACE
    from worker.training import prepared_splits

    _, train, _ = prepared_splits(spec, DEFAULT_SPACE.input_sizes()[0], cache, recipe.seed, recipe.val_fraction)
    return int(args["generations"] * args["children"] * args["epochs"] * len(train))


def _runs(session: Any, search_id: int) -> list[Any]:
    from sqlalchemy import select

    from core.db.models import Run

    return list(session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.multiplier)))


def _search_runs(store: Any, search_id: int, args: dict[str, Any], spec: Any, cache: Path) -> list[dict[str, Any]]:
    """Every run of a driven search, measured (:func:`benchmarks.cost_runs.run_entry`)."""
    from sqlalchemy import select

    from benchmarks.cost_runs import counts, run_entry, store_steps
    from core.db.models import Generation, Search

    retrained: dict[str, dict[str, Any]] = {}
    out = []
    with store.session_factory() as session:
        search = session.get_one(Search, search_id)
        planned = planned_budget(args, spec, _recipe(search.recipe), cache)
        for run in _runs(session, search_id):
            steps, genomes, pruned = store_steps(session, run.id)
            predictor = [g.predictor for g in session.scalars(select(Generation).where(
                Generation.run_id == run.id).order_by(Generation.index)) if g.predictor]
            entry = {"multiplier": run.multiplier, "flops_threshold": run.flops_threshold, "status": str(run.status),
                     "counts": counts(steps, pruned), "started_from": run.started_from,
                     "generations_predictor": predictor}
            out.append(entry | run_entry(steps, planned, args["shares"], genomes, _retrain(args), spec, cache,
                                         retrained))
    return out


def _recipe(recipe: dict[str, Any]) -> Any:
    from core.recipe import Recipe

    return Recipe.model_validate(recipe)


def _retrain(args: dict[str, Any]) -> Any:
    from core.recipe import Recipe

    return Recipe(epochs=args["retrain_epochs"], seed=0, patience=args["retrain_epochs"])


def _prior_budgets(store: Any, search_id: int) -> list[dict[str, Any]]:
    """What the earlier search of a warm-started one spent, per run."""
    from benchmarks.cost_measures import budget
    from benchmarks.cost_runs import store_steps

    with store.session_factory() as session:
        return [{"multiplier": run.multiplier, "budget": budget(store_steps(session, run.id)[0])}
                for run in _runs(session, search_id)]


def run_search(config: str, seed: int, args: dict[str, Any], work: str) -> dict[str, Any]:
    """One search of ``config`` and ``seed`` (its earlier one first, for a warm start), children trained for real;
    its runs' figures."""
    import torch

    torch.set_num_threads(1)
    from worker.trainer import TorchTrainer

    if CONFIGS[config].peer == "tpe":
        return run_tpe(seed, args, work)
    store, team_id = open_store(Path(work) / f"{re.sub(r'[^a-z0-9]+', '-', config)}-{seed}")
    spec, cache = dataset_spec(args["images"]), Path(work) / "cache"
    trainer = TorchTrainer(cache_dir=cache, threads=1)
    record: dict[str, Any] = {"config": config, "settings": CONFIGS[config].fields, "seed": seed}
    prior = CONFIGS[config].prior
    if prior is not None:
        started = time.perf_counter()
        prior_seed = seed + PRIOR_SEED
        prior_id = _create(store, team_id, request_for(CONFIGS[prior].fields, prior_seed, args, spec.name), spec)
        drive(store.session_factory, prior_id, trainer)
        record["prior"] = {"config": prior, "seed": prior_seed, "seconds": time.perf_counter() - started,
                           "runs": _prior_budgets(store, prior_id)}
    search_id = _create(store, team_id, request_for(CONFIGS[config].fields, seed, args, spec.name), spec)
    started = time.perf_counter()
    drive(store.session_factory, search_id, trainer)  # final trainings are not part of the comparison
    record["seconds"] = time.perf_counter() - started
    started = time.perf_counter()
    record["runs"] = _search_runs(store, search_id, args, spec, cache)
    record["retrain_seconds"] = time.perf_counter() - started
    return record


def run_tpe(seed: int, args: dict[str, Any], work: str) -> dict[str, Any]:
    """The TPE baseline for ``seed``: one study per run of the default search (its limits and recipe), each training
    as many networks as an affnas run plans."""
    from benchmarks.cost_runs import counts, run_entry
    from benchmarks.cost_tpe import Trained, new_study, tpe_run
    from core.db.models import Search
    from core.planner.generations import run_limits
    from search_space.devices import STM32F746G_DISCO
    from search_space.genome import Genome
    from worker.training import evaluate

    store, team_id = open_store(Path(work) / f"tpe-{seed}")
    spec, cache = dataset_spec(args["images"]), Path(work) / "cache"
    request = request_for(CONFIGS[DEFAULT].fields, seed, args, spec.name)
    search_id = _create(store, team_id, request, spec)  # never driven: its runs' limits and its recipe
    recipe, space = request.recipe(), request.resolved_space()

    def train(genome: Genome) -> Trained:
        result = evaluate(genome, spec, recipe, cache_dir=cache, threads=1)
        return Trained(result.penalty, result.val_accuracy.mean or 0.0, result.n_train * result.epochs_run)

    n_trained = args["generations"] * args["children"]
    planned = planned_budget(args, spec, recipe, cache)
    runs: list[dict[str, Any]] = []
    retrained: dict[str, dict[str, Any]] = {}
    seconds = retrain_seconds = 0.0
    with store.session_factory() as session:
        search = session.get_one(Search, search_id)
        limits = [(run.multiplier, run.flops_threshold, run_limits(search, run, STM32F746G_DISCO))
                  for run in _runs(session, search_id)]
    for index, (multiplier, threshold, run_limit) in enumerate(limits):
        started = time.perf_counter()
        steps, asked = tpe_run(new_study(seed * len(limits) + index, args["tpe_startup"]), space, run_limit, train,
                               n_trained, TPE_PROPOSALS * n_trained)
        seconds += time.perf_counter() - started
        started = time.perf_counter()
        genomes = {s.canonical: Genome.from_canonical(s.canonical) for s in steps}
        entry = {"multiplier": multiplier, "flops_threshold": threshold, "counts": counts(steps),
                 "tpe": asked}
        runs.append(entry | run_entry(steps, planned, args["shares"], genomes, _retrain(args), spec, cache, retrained))
        retrain_seconds += time.perf_counter() - started
    return {"config": "tpe", "settings": {"peer": "tpe", "n_startup_trials": args["tpe_startup"]}, "seed": seed,
            "seconds": seconds, "retrain_seconds": retrain_seconds, "runs": runs}


def order(configs: list[str], seeds: int, done: set[tuple[str, int]] | None = None) -> list[tuple[str, int]]:
    """Seed by seed, every configuration in table order (a run stopped early has compared whole seeds), but those
    ``done`` (by a resumed record)."""
    return [(config, seed) for seed in range(seeds) for config in configs if (config, seed) not in (done or set())]


COMPARED = ("generations", "children", "epochs", "retrain_epochs", "images", "multipliers", "shares", "tpe_startup")
"""The settings a resumed record must share with this run for their searches to be compared."""


def resumed(path: Path, args: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The searches of the earlier record at ``path``, each marked with the record's file and commit, and what the
    new record says of it; ``ValueError`` naming the setting when it was run with other settings than ``args``."""
    earlier = json.loads(path.read_text(encoding="utf-8"))
    if earlier.get("benchmark") != "cost":
        raise ValueError(f"{path}: not a bench_cost record (benchmark {earlier.get('benchmark')!r})")
    for key in COMPARED:
        if earlier["settings"].get(key) != args[key]:
            raise ValueError(f"{path}: its {key} is {earlier['settings'].get(key)!r}, this run's {args[key]!r}; "
                             "only searches run with the same settings are compared")
    origin = {"file": path.name, "commit": earlier["commit"], "dirty": earlier["dirty"],
              "command": earlier["command"], "started_utc": earlier["started_utc"]}
    return [s if "from" in s else s | {"from": path.name} for s in earlier["searches"]], origin


def _described(r: dict[str, Any]) -> str:
    return f"{r['config']} seed {r['seed']}: {r['seconds']:.0f} s + {r['retrain_seconds']:.0f} s retraining; " + \
        "; ".join(f"x{run['multiplier']:g} budget {run['budget']['total']:,} test mean "
                  f"{run['retrained']['test_accuracy']['mean']:.3f}" if "retrained" in run else
                  f"x{run['multiplier']:g} no best" for run in r["runs"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    search_arguments(parser, generations=4, epochs=2, name="cost")
    parser.set_defaults(seeds=5, children=4)
    parser.add_argument("--retrain-epochs", type=int, default=8)
    dataset_arguments(parser)
    parser.add_argument("--multipliers", type=float, nargs="+", default=list(MULTIPLIERS))
    parser.add_argument("--shares", type=float, nargs="*", default=list(SHARES),
                        help="checkpoints: shares of the planned budget (the run's end is always one)")
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--tpe-startup", type=int, default=10, help="TPE's n_startup_trials (Optuna's default 10)")
    parser.add_argument("--resume", type=Path, help="an earlier bench_cost record whose searches this run keeps "
                        "(same settings) and does not run again; the new record names it")
    ns = parser.parse_args()
    if DEFAULT not in ns.configs:
        parser.error(f"--configs: must include {DEFAULT!r} (every measure is against it)")
    args = {"generations": ns.generations, "children": ns.children, "epochs": ns.epochs,
            "retrain_epochs": ns.retrain_epochs, "images": ns.images, "multipliers": ns.multipliers,
            "shares": ns.shares, "tpe_startup": ns.tpe_startup}
    record: dict[str, Any] = {**provenance("cost", ["python", "-m", "benchmarks.bench_cost"]),
                              "settings": args | {"seeds": ns.seeds, "processes": ns.processes, "configs": ns.configs,
                                                  "device": "STM32F746G-DISCO"},
                              "finished": False, "searches": []}
    if ns.resume is not None:
        try:
            record["searches"], record["resumes"] = resumed(ns.resume, args)
        except (OSError, ValueError, KeyError) as exc:
            parser.error(f"--resume: {exc}")
        kept = {s["config"] for s in record["searches"]}
        record["settings"]["configs"] = ns.configs + [c for c in CONFIGS if c in kept and c not in ns.configs]
    done = {(s["config"], s["seed"]) for s in record["searches"]}
    run_searches(record, results_path(ns.out, "cost"), "The cost options at equal budget", run_search,
                 [(config, seed, args) for config, seed in order(ns.configs, ns.seeds, done)], ns.processes,
                 _described)
    return 0


if __name__ == "__main__":
    sys.exit(main())
