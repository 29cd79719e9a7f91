"""What the in-process search benchmarks share: a search through the planner on a SQLite store of its own, its
jobs run by the worker's trainer, and a results file that says how it was made.

:func:`open_store` makes the store (migrated, with a team); :func:`drive` hands the search's jobs
to :class:`worker.trainer.TorchTrainer` as a worker would (claim, train with each epoch's heartbeat, finish),
in-process instead of through RQ: every child, and, where asked, every run's final training (the
worker's own :meth:`~worker.trainer.TorchTrainer.train_final`: training, ONNX and TFLite
exports, TensorFlow Lite Micro's measurement). :mod:`benchmarks.records` holds what a results file records of its run
and writes it;
:func:`run_searches` runs a benchmark's searches a few processes at a time, rewriting its results
file after each.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import Any

from benchmarks.records import RESULTS, write_results


def open_store(data: Path) -> tuple[Any, int]:
    """A migrated SQLite store in ``data`` (created) and the id of its one team."""
    from core.db.migrate import upgrade
    from core.db.session import session_factory_for
    from core.settings import Settings
    from server.store import Store

    settings = Settings(data_dir=data, database_url=f"sqlite:///{data / 'bench.sqlite3'}", redis_url="redis://unused")
    data.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url)
    store = Store(session_factory_for(settings))
    team, _ = store.create_team("bench")
    return store, team.id


def epoch_heartbeat(factory: Any, task: Any) -> tuple[Callable[..., None], Callable[[], str | None]]:
    """The worker's epoch callback for ``task`` and its pruning question, as :class:`worker.tasks.Heartbeat` has
    them: each epoch beats to the planner with the learning curve so far (:class:`core.jobs.EpochProgress`), and the
    planner's answer (a ``prune`` search's child stopped by :mod:`core.planner.pruning`) is kept for the question."""
    from core import planner
    from core.jobs import EpochProgress
    from core.orchestrator import in_transaction

    progress = [EpochProgress(0, 0.0)]
    answer: list[str] = []

    def on_epoch(epoch: int, loss: float, val_accuracy: float | None = None) -> None:
        progress[0] = progress[0].after(epoch, loss, val_accuracy)
        liveness = in_transaction(factory, lambda s: planner.beat(s, task.job, task.search_id, progress[0]))
        if liveness.prune_reason is not None:
            answer.append(liveness.prune_reason)

    return on_epoch, lambda: answer[0] if answer else None


def drive(factory: Any, search_id: int, trainer: Any, finals: Path | None = None) -> None:
    """Start the search and run every job it hands out with ``trainer``, as a worker would, until none is left.

    Every child's epoch beats as a worker's does (:func:`epoch_heartbeat`), so learning-curve pruning acts here as it
    does under RQ; children train one at a time in the order the planner hands them out, so a child is judged against
    the siblings trained before it. ``finals``: where the final trainings write their files (``search-<id>/run-<id>``
    under it, as :func:`worker.tasks.artifacts_dir` lays them out); ``None``: final trainings are not run.
    """
    from core import planner
    from core.jobs import JobKind
    from core.orchestrator import in_transaction

    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    while jobs:
        job = jobs.pop(0)
        if job.kind not in (JobKind.TRAIN, JobKind.FINAL) or (job.kind is JobKind.FINAL and finals is None):
            continue
        task = in_transaction(factory, partial(planner.claim, job=job, worker="bench"))
        assert task is not None, job
        if job.kind is JobKind.TRAIN:
            on_epoch, should_prune = epoch_heartbeat(factory, task)
            result = trainer.train_child(task, on_epoch, lambda: False, should_prune)
        else:
            assert finals is not None
            out_dir = finals / f"search-{task.search_id}" / f"run-{task.run_id}"
            result = trainer.train_final(task, out_dir, lambda *progress: None, lambda: False)
        jobs += in_transaction(factory, partial(planner.finish, job=job, outcome=result))


def search_arguments(parser: argparse.ArgumentParser, *, generations: int, epochs: int, name: str) -> None:
    """The options every search benchmark takes: seeds, each run's generations × children × epochs, processes, and
    its results file (default ``benchmarks/results/<name>-<UTC>.json``)."""
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--generations", type=int, default=generations)
    parser.add_argument("--children", type=int, default=3)
    parser.add_argument("--epochs", type=int, default=epochs)
    parser.add_argument("--processes", type=int, default=2, help="searches run at a time")
    parser.add_argument("--out", type=Path, help=f"the results file (default: benchmarks/results/{name}-<UTC>.json)")


def dataset_arguments(parser: argparse.ArgumentParser) -> None:
    """``--images``: the size of the synthetic dataset the searches run on (:func:`dataset_spec`)."""
    from core.datasets.catalog import SYNTHETIC_IMAGES

    parser.add_argument("--images", type=int, default=SYNTHETIC_IMAGES,
                        help=f"images of the synthetic dataset ({SYNTHETIC_IMAGES}: the built-in synthetic)")


def dataset_spec(images: int) -> Any:
    """The built-in ``synthetic`` dataset, or a synthetic one of ``images`` images (the same generator)."""
    from core.datasets.catalog import BUILTIN, SYNTHETIC, SYNTHETIC_IMAGES, DatasetSpec

    if images == SYNTHETIC_IMAGES:
        return BUILTIN[SYNTHETIC]
    return DatasetSpec(f"{SYNTHETIC}-{images}", SYNTHETIC, options={"n_images": images})


def results_path(out: Path | None, name: str) -> Path:
    return out or RESULTS / f"{name}-{datetime.now(UTC):%Y%m%d-%H%M}.json"


def run_searches(record: dict[str, Any], out: Path, title: str, run: Callable[..., dict[str, Any]],
                 searches: list[tuple[Any, ...]], processes: int, describe: Callable[[dict[str, Any]], str]) -> None:
    """``run(*search, work)`` for every search, ``processes`` at a time in the order given, in a scratch directory
    ``work`` they share; each result appended to ``record["searches"]`` and ``record`` rewritten to ``out`` as it
    comes (a run stopped early keeps its finished searches), then marked finished."""
    print(f"{title}; results: {out}")
    print(f"  machine: {record['machine']}; commit {record['commit']}")
    write_results(out, record)
    started, finished = time.perf_counter(), 0
    with tempfile.TemporaryDirectory(prefix=f"affnas-bench-{record['benchmark']}-") as work, \
            ProcessPoolExecutor(max_workers=processes) as pool:  # tasks start in the order submitted
        futures = [pool.submit(run, *search, work) for search in searches]
        for future in as_completed(futures):
            r = future.result()
            record["searches"].append(r)
            record["wall_s"] = time.perf_counter() - started
            write_results(out, record)
            finished += 1
            print(f"  {finished}/{len(searches)} {describe(r)}", flush=True)
    record["finished"] = True
    record["wall_s"] = time.perf_counter() - started
    write_results(out, record)
    print(f"{finished} searches in {record['wall_s']:.0f} s; tables: python -m benchmarks.tables")
