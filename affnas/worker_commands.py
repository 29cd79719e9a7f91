"""The worker's commands: ``affnas bench-train``, ``affnas evaluate`` and ``affnas worker`` (CONTRACT §3).

Parsers only; torch and the datasets are imported when a command runs, so that
``affnas describe`` never loads them.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

from affnas.errors import CommandError


def _int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse type: an integer of at least ``minimum`` (``what`` names it in the error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {what} integer (got {text!r})") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer (got {value})")
        return value

    return parse


_positive_int = _int_at_least(1, "positive")
_non_negative_int = _int_at_least(0, "non-negative")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number (got {text!r})") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number (got {value})")
    return value


def _default_threads() -> int:
    from core.settings import get_settings

    return get_settings().torch_threads


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bench-train", help="time the worker's training step on random data of a genome's size")
    p.add_argument("genome", metavar="GENOME.json")
    p.add_argument("--seconds", type=_positive_float, default=5.0, help="how long to time (default 5)")
    p.add_argument("--threads", type=_positive_int, default=None, help="torch threads (default: settings)")
    p.add_argument("--batch", type=_positive_int, default=64, help="batch size (default 64)")
    p.set_defaults(handler=run_bench_train)

    p = sub.add_parser("evaluate", help="train a genome as a search trains a child; print validation scores")
    p.add_argument("genome", metavar="GENOME.json")
    p.add_argument("--dataset", required=True, metavar="NAME", help="a dataset name from the catalog")
    p.add_argument("--epochs", type=_positive_int, default=None, help="maximum epochs (default 10)")
    p.add_argument("--seed", type=_non_negative_int, default=None, help="seed (default 0)")
    p.add_argument("--threads", type=_positive_int, default=None, help="torch threads (default: settings)")
    p.set_defaults(handler=run_evaluate)

    p = sub.add_parser("worker", help="one queue worker (scale by starting more)")
    p.add_argument("--burst", action="store_true", help="exit when the queue is empty")
    p.add_argument("--threads", type=_positive_int, default=None, help="torch threads (default: settings)")
    p.add_argument("--name", default=None, help="worker name (default: host and pid)")
    p.set_defaults(handler=run_worker)


def _keep_freed_memory() -> None:
    """What ``affnas worker`` does to its allocator, so that these commands time and train as a worker does."""
    from core.settings import get_settings
    from worker import allocator

    allocator.configure(get_settings().worker_keep_freed_memory)


def run_bench_train(args: argparse.Namespace) -> int:
    from affnas.inputs import load_genome_file

    genome = load_genome_file(args.genome)
    from worker.bench import bench_train

    _keep_freed_memory()
    threads = args.threads or _default_threads()
    result = bench_train(genome, seconds=args.seconds, threads=threads, batch=args.batch)
    print(json.dumps(result.to_dict()))
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from affnas.inputs import load_genome_file
    from core.datasets.catalog import CatalogError, UnknownDatasetError, get_dataset
    from core.settings import get_settings

    genome = load_genome_file(args.genome)
    settings = get_settings()
    try:
        spec = get_dataset(args.dataset, settings.datasets_dir, every_team=True)  # the operator's command
    except UnknownDatasetError as exc:
        raise CommandError(f"--dataset: unknown dataset {exc.name!r}; known: {', '.join(exc.known)}") from None
    except CatalogError as exc:
        raise CommandError(f"--dataset: {exc}") from None

    from pydantic import ValidationError

    from core.recipe import DEFAULT_RECIPE, Recipe
    from worker.datasets import DatasetError
    from worker.training import evaluate

    changes = {k: v for k, v in (("epochs", args.epochs), ("seed", args.seed)) if v is not None}
    try:
        recipe = Recipe.model_validate(DEFAULT_RECIPE.model_dump() | changes)
    except ValidationError as exc:
        error = exc.errors()[0]
        raise CommandError(f"--{error['loc'][0]}: {error['msg']}") from None
    _keep_freed_memory()
    try:
        result = evaluate(genome, spec, recipe, cache_dir=settings.cache_dir,
                          threads=args.threads or settings.torch_threads)
    except DatasetError as exc:
        raise CommandError(str(exc)) from None
    print(json.dumps(result.model_dump()))
    return 0


def run_worker(args: argparse.Namespace) -> int:
    from affnas.settings_check import checked_settings
    from core.db.session import use_worker_pool

    use_worker_pool()  # before any engine of this process
    checked_settings()  # AFFNAS_TRAINER=simulated only with AFFNAS_ALLOW_SIMULATED=true
    from worker.runner import work

    return work(threads=args.threads or _default_threads(), name=args.name, burst=bool(args.burst))
