"""Search strategies at equal training budget on ``synthetic``: which finds the better network?

Run from the repository root (every configuration of BENCHMARKS.md's two "strategies" tables in one run)::

    .venv/bin/python -m benchmarks.bench_strategies --seeds 3 --generations 4 --children 3 --epochs 2 \\
        --retrain-epochs 8 --processes 2

Each configuration (evolution with ``step`` and with ``resample`` mutations, aging, random, and the
successive-halving ones) runs as a real search through the planner (the same code the service runs:
proposal, rejection, dedup, generation barrier) on a SQLite store of its own, thresholds ×0.5 and ×2,
for every seed; children are trained for real by the worker's trainer (one thread), in-process
instead of through RQ. Every configuration trains the same number of children for the same epochs
(a halving configuration runs as many generations as the same budget buys).

**Scored on the test split.** The search selects each run's best genome on the validation split, so
its validation score flatters it. The best genome is therefore trained again from scratch with one
fixed recipe (``--retrain-epochs``, seed 0, the best epoch by validation loss kept, as the worker's
child training does) and scored on the dataset's fixed **test** split, which no search decision
saw (:func:`worker.final.score_predictions`, the scores of the worker's final training); the
retrained validation scores are kept beside them. The tables lead with the test figures.

**The budget, counted once.** Training a child costs its training crops × the epochs it trained
(``images_trained``: under halving, all its rungs). Two figures are recorded per run:

- ``budget.spent``: images × epochs the run's children trained; plus ``budget.reused``: the cost of
  results it took from the search's other run (same genome, same training: the planner's dedup);
  ``budget.total`` is their sum, what the run alone would have spent. A child repeated within the
  run costs nothing (it is not trained again). A child that inherits its parent's weights costs
  only its own epochs here: the parent's epochs are already counted, once, as the parent's own.
- ``best_training``: for the best network, the images × epochs its *weights* saw: its own
  (``own``) plus, when it started from its parent's weights, the parent's own training and so on
  up the inheritance chain (``inherited``). This is not spent again, so it is not added to the
  budget; it says how much training a search score under inheritance rests on (the retrained
  figures do not inherit anything).

Also recorded: each run's best-so-far penalty against ``budget.total``, so the tables can say at
which budget a configuration reached the default's (evolution, step) final best of the same seed
and threshold. Raw results go to one JSON file per benchmark run (``benchmarks/results/
strategies-<UTC time>.json``), rewritten after every finished search (a run stopped early keeps
its finished searches), with the command line, the machine, the commit and the settings;
``python -m benchmarks.tables`` makes BENCHMARKS.md's tables from those files. The four
configurations of the first table run all seeds first, then the halving ones. Two searches
run at a time (``--processes``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.inprocess import drive, open_store, results_path, run_searches, search_arguments
from benchmarks.records import provenance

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


FIRST_TABLE = ("evolution/step", "evolution/resample", "aging/resample", "random")
"""The first table's configurations: they run (every seed) before the others."""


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


def retrain_and_score(genome: Any, spec: Any, recipe: Any, cache: Path) -> dict[str, Any]:
    """Train ``genome`` from scratch with ``recipe`` as a child is trained; its validation and test scores.

    The same steps as :func:`worker.training.evaluate` (seeded model, optimiser and shuffling, the best
    epoch by validation loss), keeping the best epoch's weights, which then predict the test split.
    """
    import numpy as np
    import torch

    from search_space.build import build_model
    from worker.datasets import load_splits
    from worker.final import score_predictions
    from worker.metrics import mean_iou, per_class_accuracy
    from worker.training import TensorData, fit, make_optimizer, predict, prepared_splits

    torch.set_num_threads(1)
    started = time.perf_counter()
    _, train, val = prepared_splits(spec, genome.input_size, cache, recipe.seed, recipe.val_fraction)
    test_split = load_splits(spec, genome.input_size, cache_dir=cache, seed=recipe.seed,
                             val_fraction=recipe.val_fraction).test
    torch.manual_seed(recipe.seed)
    model = build_model(genome, channels_last=True)
    optimizer = make_optimizer(model, recipe.lr)
    generator = torch.Generator().manual_seed(recipe.seed)
    state = fit(model, optimizer, train, val, max_epochs=recipe.epochs, patience=recipe.patience,
                batch_size=recipe.batch_size, seed=recipe.seed, keep_weights=True, generator=generator)
    confusion = state.best_confusion_matrix()
    assert state.best_weights is not None
    model.load_state_dict(state.best_weights)
    _, preds = predict(model, TensorData(test_split))
    scores = score_predictions(np.asarray(test_split.masks), preds)
    return {"epochs": recipe.epochs, "epochs_run": state.epochs_run, "best_epoch": state.best_epoch,
            "images_trained": len(train) * state.epochs_run, "n_train": len(train), "n_val": len(val),
            "n_test": len(preds), "val_accuracy": per_class_accuracy(confusion), "val_miou": mean_iou(confusion),
            "test_accuracy": scores["test_accuracy"], "test_miou": scores["test_miou"],
            "test_iou": scores["test_iou"], "seconds": time.perf_counter() - started}


def _lineage(session: Any, row: Any) -> dict[str, Any]:
    """The images × epochs the weights of ``row`` saw: its own, and what it inherited (up the chain)."""
    from core.db.models import Candidate

    own, inherited, chain, seen = row.images_trained or 0, 0, [], {row.id}
    current = row
    while current.inherited and current.inherited.get("parent_candidate_id") not in seen:
        parent = session.get(Candidate, current.inherited["parent_candidate_id"])
        if parent is None:
            break
        seen.add(parent.id)
        inherited += parent.images_trained or 0
        chain.append(parent.canonical)
        current = parent
    return {"own": own, "inherited": inherited, "weights_saw": own + inherited, "inherited_from": chain}


def _budget(session: Any, run_id: int, children: list[Any]) -> tuple[dict[str, int], list[list[float | None]]]:
    """The run's budget (the module's docstring) and its best-so-far penalty against it."""
    from core.db.models import Candidate
    from core.states import CandidateStatus

    spent = reused = 0
    best = float("inf")
    curve: list[list[float | None]] = []
    for c in children:
        if c.status == CandidateStatus.SUCCEEDED:
            spent += c.images_trained or 0
        elif c.status == CandidateStatus.CACHED and c.cached_from_id is not None:
            source = session.get(Candidate, c.cached_from_id)
            if source is not None and source.run_id != run_id:  # trained by the other run of the search
                reused += c.images_trained or 0
        if c.penalty is not None and c.fully_trained:  # a lower rung's penalty is not the recipe's
            best = min(best, c.penalty)
        curve.append([spent + reused, best if best != float("inf") else None])
    return {"spent": spent, "reused": reused, "total": spent + reused}, curve


def run_search(config: str, seed: int, args: dict[str, Any], work: str) -> dict[str, Any]:
    """One search of ``config`` and ``seed`` through the planner, children trained for real; its runs' figures."""
    import torch

    torch.set_num_threads(1)
    from sqlalchemy import select

    from core.datasets.catalog import BUILTIN
    from core.db.models import Candidate, Run
    from core.orchestrator import create_search
    from core.recipe import Recipe
    from core.states import CandidateStatus
    from search_space.classes import ACCURACY_KEYS
    from search_space.devices import STM32F746G_DISCO
    from search_space.genome import Genome
    from server.schemas.searches import SearchRequest
    from server.submission import new_search
    from worker.trainer import TorchTrainer

    data = Path(work) / f"{config.replace('/', '-')}-{seed}"
    store, team_id = open_store(data)
    factory = store.session_factory
    fields = {k: v for k, v in CONFIGS[config].items() if k != "budget"}
    generations = generations_for(CONFIGS[config], args["generations"], args["children"], args["epochs"])
    request = SearchRequest(dataset="synthetic", flops_multipliers=list(MULTIPLIERS), generations=generations,
                            children=args["children"], epochs=args["epochs"], seed=seed, **fields)
    search_id = create_search(store.session_factory, new_search(team_id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    cache = Path(work) / "cache"  # the preprocessed dataset, shared by every search
    trainer = TorchTrainer(cache_dir=cache, threads=1)  # the worker's: rungs resume, children inherit
    started = time.perf_counter()
    drive(factory, search_id, trainer)  # final trainings are not part of the comparison
    search_seconds = time.perf_counter() - started
    retrain = Recipe(epochs=args["retrain_epochs"], seed=0, patience=args["retrain_epochs"])
    runs = []
    with factory() as session:
        for run in session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.multiplier)):
            children = list(session.scalars(select(Candidate).where(
                Candidate.run_id == run.id, Candidate.slot.is_not(None)).order_by(
                Candidate.generation, Candidate.slot)).all())
            budget, curve = _budget(session, run.id, children)
            entry: dict[str, Any] = {
                "multiplier": run.multiplier, "status": str(run.status), "generations": generations,
                "children": len(children),
                "trained": sum(c.status == CandidateStatus.SUCCEEDED for c in children),
                "deduplicated": sum(c.status == CandidateStatus.CACHED for c in children),
                "budget": budget, "curve": curve}
            best_row = session.get(Candidate, run.best_candidate_id) if run.best_candidate_id else None
            if best_row is not None:
                entry |= {"best": best_row.canonical, "best_generation": best_row.generation,
                          "best_mflops": best_row.flops / 1e6, "search_penalty": best_row.penalty,
                          "search_val": {k: getattr(best_row, f"val_acc_{k}") for k in ACCURACY_KEYS},
                          "best_training": _lineage(session, best_row),
                          "retrained": retrain_and_score(Genome.from_dict(best_row.genome), BUILTIN["synthetic"],
                                                         retrain, cache)}
            runs.append(entry)
    return {"config": config, "settings": CONFIGS[config], "seed": seed, "seconds": search_seconds, "runs": runs}


def order(configs: list[str], seeds: int) -> list[tuple[str, int]]:
    """The searches to run: the first table's configurations for every seed, then the others for every seed."""
    first = [c for c in configs if c in FIRST_TABLE]
    rest = [c for c in configs if c not in FIRST_TABLE]
    return [(c, s) for group in (first, rest) for s in range(seeds) for c in group]


def _described(r: dict[str, Any]) -> str:
    return f"{r['config']} seed {r['seed']}: {r['seconds']:.0f} s; " + "; ".join(
        f"x{run['multiplier']:g} {run.get('best', '-')} test mean {run['retrained']['test_accuracy']['mean']:.3f}"
        if "retrained" in run else f"x{run['multiplier']:g} no best" for run in r["runs"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    search_arguments(parser, generations=4, epochs=2, name="strategies")
    parser.add_argument("--retrain-epochs", type=int, default=8)
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ns = parser.parse_args()
    args = {"generations": ns.generations, "children": ns.children, "epochs": ns.epochs,
            "retrain_epochs": ns.retrain_epochs}
    record: dict[str, Any] = {**provenance("strategies", ["python", "-m", "benchmarks.bench_strategies"]),
                              "settings": args | {"seeds": ns.seeds, "processes": ns.processes,
                                                  "multipliers": list(MULTIPLIERS), "configs": ns.configs},
                              "finished": False, "searches": []}
    run_searches(record, results_path(ns.out, "strategies"), "Search strategies at equal budget on synthetic",
                 run_search, [(config, seed, args) for config, seed in order(ns.configs, ns.seeds)], ns.processes,
                 _described)
    return 0


if __name__ == "__main__":
    sys.exit(main())
