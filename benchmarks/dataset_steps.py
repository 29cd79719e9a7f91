"""The steps :mod:`benchmarks.bench_dataset` runs in a process of their own (so that its memory is theirs alone).

``preprocess``: the worker's own preprocessing, :func:`worker.datasets.load_splits` of a catalog dataset
at each ``--input-size`` into the data directory's cache (``AFFNAS_DATA_DIR``), with the worker's allocator
setting (:mod:`worker.allocator`); prints one JSON object with each size's seconds, whether it decoded the
files, and the split sizes.

``evaluate``: ``affnas evaluate`` itself (:func:`affnas.cli.main`), with :func:`worker.training.train_epoch`
wrapped to print, on stderr, one ``EPOCH {json}`` line per training epoch: its ``time.time()`` start and end,
the process's CPU seconds in it, and the images its batches held. Nothing else is changed: the wrapper calls
the function it replaces.

    .venv/bin/python -m benchmarks.dataset_steps preprocess --dataset NAME --input-size 32 [--input-size 46]
    .venv/bin/python -m benchmarks.dataset_steps evaluate GENOME.json --dataset NAME [affnas evaluate's options]
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

EPOCH_PREFIX = "EPOCH "


def preprocess(dataset: str, input_sizes: list[int]) -> dict[str, Any]:
    from core.datasets.catalog import get_dataset
    from core.settings import get_settings
    from worker import allocator
    from worker.datasets import load_splits

    settings = get_settings()
    allocator.configure(settings.worker_keep_freed_memory)  # as `affnas worker` does before it trains anything
    spec = get_dataset(dataset, settings.datasets_dir, every_team=True)
    sizes = []
    for size in input_sizes:
        start = time.perf_counter()
        splits = load_splits(spec, size, cache_dir=settings.cache_dir)
        sizes.append({"input_size": size, "seconds": time.perf_counter() - start, "decoded": splits.decoded,
                      "n_train": len(splits.train), "n_val": len(splits.val), "n_test": len(splits.test),
                      "skipped": splits.skipped, "empty_masks": splits.empty_masks, "ended_at": time.time()})
    return {"sizes": sizes}


def _timed_epochs() -> None:
    """Wrap :func:`worker.training.train_epoch` (looked up by :func:`worker.training.fit` at each call)."""
    from worker import training

    bare = training.train_epoch

    def timed(step: training.TrainStep, data: training.TensorData, batch_size: int, generator: Any) -> float:
        start, cpu_start = time.time(), time.process_time()
        loss = bare(step, data, batch_size, generator)
        images = max(1, len(data) // batch_size) * batch_size if len(data) >= batch_size else len(data)
        print(EPOCH_PREFIX + json.dumps({"start": start, "end": time.time(), "cpu_seconds": time.process_time() -
                                         cpu_start, "images": images}), file=sys.stderr, flush=True)
        return loss

    training.train_epoch = timed


def main(argv: list[str]) -> int:
    if argv[:1] == ["preprocess"]:
        import argparse

        p = argparse.ArgumentParser(prog="dataset_steps preprocess")
        p.add_argument("--dataset", required=True)
        p.add_argument("--input-size", type=int, action="append", required=True)
        args = p.parse_args(argv[1:])
        print(json.dumps(preprocess(args.dataset, args.input_size)))
        return 0
    if argv[:1] == ["evaluate"]:
        from affnas.cli import main as affnas_main

        _timed_epochs()
        return affnas_main(argv)
    print("usage: dataset_steps {preprocess,evaluate} ...", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
