"""Do the final models fit the board? Default constraints against ``["latency"]``, on TFLM's measured figures.

Run from the repository root (BENCHMARKS.md's "fit" table)::

    .venv/bin/python -m benchmarks.bench_fit --seeds 3 --generations 2 --children 3 --epochs 1 \\
        --final-epochs 1 --images 1000 --precisions int8 fp32 --processes 2

For every seed, precision and constraints setting (``default``: the search's default
``["latency", "sram", "flash"]``, which rejects before training a child whose TFLM arena or
``.tflite`` file, predicted at the search's precision, exceeds the device's SRAM or flash;
``latency``: ``["latency"]``, the paper's Flops threshold alone), one threshold search (×0.5, ×1,
×2 and ×4 by default) on the STM32F746G-DISCO (320 KiB SRAM, 1 MiB flash), on a synthetic dataset
of ``--images`` images (the built-in ``synthetic``'s generator; 3,000 is the built-in itself), runs
through the planner on a SQLite store of its own (:mod:`benchmarks.inprocess`), its children trained for real
by the worker's trainer on one thread. The strategy is ``random`` by default: at two generations
the default ``evolution`` with ±1-step mutations does not leave the minimal start network, whose
every child fits either way, while random samples spread over what each threshold admits.

Then every run's best genome gets the worker's own final training
(:meth:`worker.trainer.TorchTrainer.train_final`: a short training, the ONNX export, both
``.tflite`` files, fp32 and full-int8, each run on every test crop by TensorFlow Lite Micro), and
the search is read back as the API answers it (:meth:`server.store.Store.get_search`). Recorded per
run: the deliverable (the file at the search's precision) with its measured arena and file size,
its figures predicted when the search judged the child, ``fits_device`` and any contradiction
between the two; both files' measured figures; the children rejected by each constraint (``random``
redraws a sample that breaks one without recording it) and the trained children predicted not to
fit (``trained_over_device``: none under the default constraints, by construction).

**How fit is judged:** on the measured figures only (:func:`search_space.deployment.fits_device`):
the arena TFLM allocates at most the device's SRAM and the ``.tflite`` file at most its flash. A
final model whose files were not measured (no TFLite export) counts as not fitting.

Raw results: ``benchmarks/results/fit-<UTC time>.json``, rewritten after every finished search,
with the command line, the machine, the commit and the settings; ``python -m benchmarks.tables``
makes BENCHMARKS.md's table from the newest file.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Iterable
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
from search_space.constraints import DEFAULT_CONSTRAINTS, LATENCY, REJECTED_OVER_THRESHOLD

SETTINGS: dict[str, tuple[str, ...]] = {"default": DEFAULT_CONSTRAINTS, "latency": (LATENCY,)}
"""The constraints settings compared, by the name the results and the table use."""
MULTIPLIERS = (0.5, 1.0, 2.0, 4.0)


def plan(seeds: int, precisions: Iterable[str], settings: Iterable[str]) -> list[tuple[int, str, str]]:
    """The searches to run, (seed, precision, constraints setting): every seed of the first precision before the next
    (the default, int8, first), and every setting of a seed side by side, so that a run stopped early has compared
    the settings on the same seeds at the precisions it reached."""
    wanted = list(settings)
    return [(seed, precision, setting) for precision in precisions for seed in range(seeds) for setting in wanted]


def rejected_by(reasons: Iterable[str | None]) -> dict[str, int]:
    """How many rejected children each constraint rejected, from their rejection reasons (``None``: not rejected):
    ``flops_over_threshold: ...`` is the ``latency`` constraint's, ``sram: ...`` and ``flash: ...`` their own."""
    counts: Counter[str] = Counter()
    for reason in reasons:
        if reason:
            head = reason.split(":", 1)[0]
            counts[LATENCY if head == REJECTED_OVER_THRESHOLD else head] += 1
    return dict(sorted(counts.items()))


@dataclass
class TimedTrainer:
    """The worker's trainer, timed: seconds spent on children and on final trainings."""

    trainer: Any
    seconds: dict[str, float] = field(default_factory=lambda: {"children": 0.0, "finals": 0.0})

    def _timed(self, kind: str, train: Any, *args: Any) -> Any:
        started = time.perf_counter()
        try:
            return train(*args)
        finally:
            self.seconds[kind] += time.perf_counter() - started

    def train_child(self, *args: Any) -> Any:
        return self._timed("children", self.trainer.train_child, *args)

    def train_final(self, *args: Any) -> Any:
        return self._timed("finals", self.trainer.train_final, *args)


def _final(run: Any) -> dict[str, Any] | None:
    """What a run's final model says of its fit (``run`` as the API answers it)."""
    final = run.final
    if final is None:
        return None
    metrics = final.metrics or {}
    return {"status": str(final.status), "tflite_status": str(final.tflite_status) if final.tflite_status else None,
            "tflite_error": final.tflite_error, "epochs_run": metrics.get("epochs_run"),
            "test_mean": (metrics.get("test_accuracy") or {}).get("mean"),
            "measured": final.measured.model_dump(mode="json") if final.measured else None,
            "fits_device": final.fits_device.model_dump(mode="json") if final.fits_device else None,
            "deliverable": final.deliverable.model_dump(mode="json") if final.deliverable else None}


def run_search(seed: int, precision: str, setting: str, args: dict[str, Any], work: str) -> dict[str, Any]:
    """One threshold search through the planner, children and final trainings by the worker's trainer."""
    import torch

    torch.set_num_threads(1)
    from sqlalchemy import select

    from core.db.models import Candidate
    from core.orchestrator import create_search
    from core.states import CandidateStatus
    from search_space.devices import STM32F746G_DISCO
    from server.schemas.searches import SearchRequest
    from server.submission import new_search
    from worker.trainer import TorchTrainer

    data = Path(work) / f"{precision}-{setting}-{seed}"
    store, team_id = open_store(data)
    spec = dataset_spec(args["images"])
    request = SearchRequest(dataset=spec.name, flops_multipliers=list(args["multipliers"]),
                            generations=args["generations"], children=args["children"], epochs=args["epochs"],
                            final_epochs=args["final_epochs"], seed=seed, strategy=args["strategy"],
                            mutation=args["mutation"], precision=precision, constraints=list(SETTINGS[setting]))
    search_id = create_search(store.session_factory, new_search(team_id, request, spec, STM32F746G_DISCO,
                                                                request.resolved_space()))
    trainer = TimedTrainer(TorchTrainer(cache_dir=Path(work) / "cache", threads=1))  # the cache: shared
    started = time.perf_counter()
    drive(store.session_factory, search_id, trainer, finals=data / "artifacts")
    seconds = time.perf_counter() - started
    view = store.get_search(team_id, search_id)
    assert view is not None
    device = view.device_profile
    runs = []
    with store.session_factory() as session:
        for run in view.runs:
            rows = session.scalars(select(Candidate).where(Candidate.run_id == run.id)).all()
            best = run.best
            runs.append({
                "multiplier": run.multiplier, "flops_threshold": run.flops_threshold, "status": str(run.status),
                "trained": sum(c.status == CandidateStatus.SUCCEEDED for c in rows),
                "rejected_by": rejected_by(c.rejection_reason for c in rows),
                "trained_over_device": sum(c.status == CandidateStatus.SUCCEEDED and c.fits_device is False
                                           for c in rows),
                "best": best.canonical if best else None, "best_mflops": best.flops / 1e6 if best else None,
                "best_predicted": {"arena_bytes": best.predicted_arena_bytes,
                                   "tflite_bytes": best.predicted_tflite_bytes,
                                   "fits_device": best.fits_device} if best else None,
                "final": _final(run)})
    return {"seed": seed, "precision": precision, "constraints": setting, "constraint_names": list(SETTINGS[setting]),
            "device": {"name": device.name, "sram_bytes": device.sram_bytes, "flash_bytes": device.flash_bytes},
            "status": str(view.status), "seconds": seconds, "trainer_seconds": trainer.seconds, "runs": runs}


def _described(r: dict[str, Any]) -> str:
    parts = []
    for run in r["runs"]:
        d = (run["final"] or {}).get("deliverable") or {}
        arena = f"{d['arena_bytes'] / 1024:,.0f} KiB" if d.get("arena_bytes") is not None else "-"
        parts.append(f"x{run['multiplier']:g} {arena} fits {d.get('fits_device')}")
    seconds = r["trainer_seconds"]
    return (f"{r['precision']} {r['constraints']} seed {r['seed']}: {r['seconds']:.0f} s (children "
            f"{seconds['children']:.0f} s, finals {seconds['finals']:.0f} s); " + "; ".join(parts))


def main() -> int:
    from search_space.precisions import PRECISIONS

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    search_arguments(parser, generations=2, epochs=1, name="fit")
    parser.add_argument("--final-epochs", type=int, default=1)
    dataset_arguments(parser)
    parser.add_argument("--strategy", default="random")
    parser.add_argument("--mutation", default="step")
    parser.add_argument("--multipliers", type=float, nargs="+", default=list(MULTIPLIERS))
    parser.add_argument("--precisions", nargs="+", default=[PRECISIONS.default], choices=PRECISIONS.names())
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    ns = parser.parse_args()
    args = {"generations": ns.generations, "children": ns.children, "epochs": ns.epochs,
            "final_epochs": ns.final_epochs, "images": ns.images, "strategy": ns.strategy, "mutation": ns.mutation,
            "multipliers": ns.multipliers}
    record: dict[str, Any] = {**provenance("fit", ["python", "-m", "benchmarks.bench_fit"]),
                              "settings": args | {"seeds": ns.seeds, "precisions": ns.precisions,
                                                  "constraints": {s: list(SETTINGS[s]) for s in ns.settings},
                                                  "processes": ns.processes},
                              "finished": False, "searches": []}
    run_searches(record, results_path(ns.out, "fit"), "Final models' fit, default constraints against latency alone",
                 run_search, [(*search, args) for search in plan(ns.seeds, ns.precisions, ns.settings)],
                 ns.processes, _described)
    return 0


if __name__ == "__main__":
    sys.exit(main())
