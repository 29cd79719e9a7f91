"""One Pareto search against the paper's threshold runs at equal training budget: whose networks are worth more?

Run from the repository root (BENCHMARKS.md's "pareto" table)::

    .venv/bin/python -m benchmarks.bench_pareto --seeds 3 --generations 2 --children 3 --epochs 1 \\
        --retrain-epochs 3 --images 1000 --processes 2

Per seed, two searches through the planner on SQLite stores of their own (:mod:`benchmarks.inprocess`), children
trained for real by the worker's trainer on one thread, on the STM32F746G-DISCO, default constraints, int8:

- **threshold**: the paper's search, ``evolution`` (``step``), one run per multiplier (×0.25, ×0.5, ×1, ×2, ×4),
  each of ``--generations`` × ``--children`` × ``--epochs``;
- **pareto**: ``objective: "pareto"`` with the same multipliers (its one run under ×4's threshold, NSGA-II over
  validation error, predicted latency and predicted arena), the same children per generation and epochs, and as
  many generations as give it the same budget (:func:`matched_generations`: runs × generations).

**The budget** is counted as :mod:`benchmarks.bench_strategies` counts it: images × epochs its children trained
(``spent``, summed over its runs), plus what a run took from another run of the search (``reused``: the planner's
dedup); ``planned`` is children × epochs × training images per generation, summed over the runs.

**Scored on the test split.** Every member of the pareto run's non-dominated front (of its fully trained
children; when there are more than ``--front``, the ``--front`` that :func:`search_space.pareto.front_spread`
spreads along latency, as the final trainings are chosen) and each threshold run's best network are trained
again from scratch with one fixed recipe (:func:`benchmarks.bench_strategies.retrain_and_score`,
``--retrain-epochs``, seed 0) and scored on the dataset's test split. Each network is the point (1 − test mean
accuracy, predicted latency s, predicted arena bytes at int8), all in **one** objective space,
:meth:`ObjectiveSpace.for_run(device, ×4's threshold) <search_space.pareto.ObjectiveSpace.for_run>` (reference:
error 1, ×4's threshold's latency, the device's SRAM; ideal: error 0, the latency at 0 Flops, 0 bytes).
:func:`compare` gives the hypervolume of the pareto set, of the five threshold bests together and how many of the
five a retrained pareto member dominates, and the same on the search's validation errors.

Raw results: ``benchmarks/results/pareto-<UTC time>.json``, rewritten after every finished search.
"""

from __future__ import annotations

import argparse
import sys
import time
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

MULTIPLIERS = (0.25, 0.5, 1.0, 2.0, 4.0)
KINDS = ("threshold", "pareto")
FRONT = 6
"""At most this many pareto front members are retrained (spread along latency)."""


def matched_generations(runs: int, generations: int) -> int:
    """The pareto search's generations (its one run, the same children and epochs) that spend what ``runs`` threshold
    runs of ``generations`` each spend."""
    if runs < 1 or generations < 1:
        raise ValueError(f"runs and generations: must be at least 1 (got {runs}, {generations})")
    return runs * generations


def _space(space: dict[str, list[float]]) -> Any:
    from search_space.pareto import Objectives, ObjectiveSpace

    ideal, reference = space["ideal"], space["reference"]
    return ObjectiveSpace(ideal=Objectives(ideal[0], ideal[1], int(ideal[2])),
                          reference=Objectives(reference[0], reference[1], int(reference[2])))


def _point(network: dict[str, Any], error: str) -> Any:
    from search_space.pareto import Objectives

    return Objectives(network[error], network["predicted_latency_s"], network["predicted_arena_bytes"])


def compare(threshold: dict[str, Any], pareto: dict[str, Any]) -> dict[str, Any]:
    """The two searches of one seed compared in the pareto search's objective space (×4's threshold): per error
    (``test``: 1 − the retrained test mean accuracy; ``val``: the search's validation error, its penalty) the
    hypervolume of the pareto networks, of the threshold bests together, and how many threshold bests some pareto
    network dominates."""
    from search_space.pareto import dominates

    space = _space(pareto["space"])
    out: dict[str, Any] = {"seed": pareto["seed"], "budget": {k: s["budget"] for k, s in
                                                              (("threshold", threshold), ("pareto", pareto))}}
    for error in ("test_error", "val_error"):
        ours = [_point(n, error) for n in pareto["networks"] if n.get(error) is not None]
        theirs = [_point(n, error) for n in threshold["networks"] if n.get(error) is not None]
        dominated = sum(any(dominates(o.point, t.point) for o in ours) for t in theirs)
        key = error.split("_")[0]
        out[key] = {"hv_pareto": space.hypervolume(ours), "hv_threshold": space.hypervolume(theirs),
                    "dominated": dominated, "threshold_bests": len(theirs), "pareto_networks": len(ours)}
    return out


def comparisons(searches: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`compare` for every seed both of whose searches finished, by seed."""
    by_seed: dict[int, dict[str, dict[str, Any]]] = {}
    for s in searches:
        by_seed.setdefault(s["seed"], {})[s["kind"]] = s
    return [compare(pair["threshold"], pair["pareto"]) for seed, pair in sorted(by_seed.items()) if len(pair) == 2]


def _network(row: Any, run: Any, device: Any, precision: str, retrain: Any, spec: Any, cache: Path) -> dict[str, Any]:
    """A trained child of ``run``: its search-time objectives and its retrained test scores."""
    from benchmarks.bench_strategies import retrain_and_score
    from core.planner.objectives import candidate_objectives
    from search_space.genome import Genome

    objectives = candidate_objectives(row, device, precision)
    retrained = retrain_and_score(Genome.from_dict(row.genome), spec, retrain, cache)
    test_mean = (retrained.get("test_accuracy") or {}).get("mean")
    return {"multiplier": run.multiplier, "canonical": row.canonical, "generation": row.generation,
            "mflops": row.flops / 1e6, "predicted_latency_s": objectives.predicted_latency_s,
            "predicted_arena_bytes": objectives.predicted_arena_bytes, "val_error": objectives.error,
            "test_error": 1.0 - test_mean if test_mean is not None else None, "retrained": retrained}


def _chosen(session: Any, kind: str, run: Any, device: Any, precision: str) -> tuple[list[Any], dict[str, Any]]:
    """The children of ``run`` to retrain: a threshold run's best; the pareto run's front (spread, if too many)."""
    from core.db.models import Candidate
    from core.planner.objectives import contenders, trained_candidates
    from search_space.pareto import front_spread, non_dominated

    if kind == "threshold":
        best = session.get(Candidate, run.best_candidate_id) if run.best_candidate_id else None
        return ([best] if best is not None else []), {}
    trained = trained_candidates(session, run.id)
    points = [c.objectives.point for c in contenders(trained, device, precision)]
    front = non_dominated(points)
    chosen = [front[i] for i in front_spread([points[i] for i in front], FRONT)] if front else []
    return [trained[i] for i in chosen], {"trained": len(trained), "front": len(front), "retrained": len(chosen)}


def run_search(kind: str, seed: int, args: dict[str, Any], work: str) -> dict[str, Any]:
    """One search of ``kind`` (threshold or pareto) and ``seed``; its budget and its retrained networks."""
    import torch

    torch.set_num_threads(1)
    from sqlalchemy import select

    from benchmarks.bench_strategies import _budget
    from core.db.models import Candidate, Run
    from core.orchestrator import create_search
    from core.recipe import Recipe
    from search_space.devices import STM32F746G_DISCO
    from search_space.pareto import ObjectiveSpace
    from server.schemas.searches import SearchRequest
    from server.submission import new_search
    from worker.trainer import TorchTrainer

    data = Path(work) / f"{kind}-{seed}"
    store, team_id = open_store(data)
    spec = dataset_spec(args["images"])
    generations = args["generations"] if kind == "threshold" else \
        matched_generations(len(args["multipliers"]), args["generations"])
    fields: dict[str, Any] = {"strategy": "evolution", "mutation": "step"} if kind == "threshold" else \
        {"objective": "pareto"}
    request = SearchRequest(dataset=spec.name, flops_multipliers=list(args["multipliers"]), generations=generations,
                            children=args["children"], epochs=args["epochs"], seed=seed, precision="int8", **fields)
    device = STM32F746G_DISCO
    search_id = create_search(store.session_factory, new_search(team_id, request, spec, device,
                                                                request.resolved_space()))
    cache = Path(work) / "cache"
    started = time.perf_counter()
    drive(store.session_factory, search_id, TorchTrainer(cache_dir=cache, threads=1))
    seconds = time.perf_counter() - started
    retrain = Recipe(epochs=args["retrain_epochs"], seed=0, patience=args["retrain_epochs"])
    budget = {"spent": 0, "reused": 0, "total": 0}
    networks: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    front: dict[str, int] = {}
    space: dict[str, list[float]] | None = None
    with store.session_factory() as session:
        for run in session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.multiplier)):
            children = list(session.scalars(select(Candidate).where(
                Candidate.run_id == run.id, Candidate.slot.is_not(None)).order_by(Candidate.generation,
                                                                                  Candidate.slot)).all())
            run_budget, _ = _budget(session, run.id, children)
            budget = {k: budget[k] + run_budget[k] for k in budget}
            runs.append({"multiplier": run.multiplier, "flops_threshold": run.flops_threshold,
                         "status": str(run.status), "children": len(children), "budget": run_budget})
            if space is None or run.multiplier == max(args["multipliers"]):
                s = ObjectiveSpace.for_run(device, run.flops_threshold)
                space = {"ideal": list(s.ideal.point), "reference": list(s.reference.point)}
            rows, front = _chosen(session, kind, run, device, request.precision)
            networks += [_network(row, run, device, request.precision, retrain, spec, cache) for row in rows]
    n_train = networks[0]["retrained"]["n_train"] if networks else None
    budget["planned"] = (n_train or 0) * args["epochs"] * args["children"] * generations * len(runs)
    return {"kind": kind, "seed": seed, "generations": generations, "seconds": seconds, "status": "done",
            "budget": budget, "space": space, "runs": runs, "front": front or None, "networks": networks}


def order(seeds: int) -> list[tuple[str, int]]:
    """Both searches of a seed side by side, seed by seed (a run stopped early has compared whole seeds)."""
    return [(kind, seed) for seed in range(seeds) for kind in KINDS]


def _described(r: dict[str, Any]) -> str:
    errors = ", ".join(f"{n['test_error']:.3f}" if n["test_error"] is not None else "-" for n in r["networks"])
    return (f"{r['kind']} seed {r['seed']}: {r['seconds']:.0f} s, budget {r['budget']['total']:,} "
            f"(planned {r['budget']['planned']:,}); test errors {errors}")


def main() -> int:

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    search_arguments(parser, generations=2, epochs=1, name="pareto")
    parser.add_argument("--retrain-epochs", type=int, default=3)
    dataset_arguments(parser)
    parser.add_argument("--multipliers", type=float, nargs="+", default=list(MULTIPLIERS))
    ns = parser.parse_args()
    args = {"generations": ns.generations, "children": ns.children, "epochs": ns.epochs,
            "retrain_epochs": ns.retrain_epochs, "images": ns.images, "multipliers": ns.multipliers}
    record: dict[str, Any] = {**provenance("pareto", ["python", "-m", "benchmarks.bench_pareto"]),
                              "settings": args | {"seeds": ns.seeds, "processes": ns.processes, "front": FRONT,
                                                  "precision": "int8", "device": "STM32F746G-DISCO"},
                              "finished": False, "searches": []}
    out = results_path(ns.out, "pareto")
    run_searches(record, out, "One Pareto search against the threshold runs at equal budget", run_search,
                 [(kind, seed, args) for kind, seed in order(ns.seeds)], ns.processes, _described)
    record["comparisons"] = comparisons(record["searches"])
    from benchmarks.records import write_results

    write_results(out, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
