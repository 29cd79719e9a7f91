"""Where a training process's resident memory goes, batch by batch: glibc's heap against the bytes in use in it.

Trains a genome on a catalog dataset's cached splits in this process, as ``affnas evaluate`` does (the worker's
allocator setting, :func:`worker.training.prepared_splits`, its train step, a validation pass after each epoch),
for ``--epochs`` epochs, and after every training step and every validation pass records VmRSS, RssAnon and
RssFile (``/proc/self/status``) and, from glibc's ``mallinfo2``, the size of the main heap (``arena``), the bytes
allocated in it (``uordblks``) and the bytes in mmap'd blocks (``hblkhd``). A heap that grows while the bytes in
use stay the same is fragmentation: freed activation blocks that no longer fit the next request.
``--dense-max-mib`` overrides :data:`worker.tensor_data.DENSE_MAX_BYTES` (0: every split read per batch).

Writes ``benchmarks/results/heap-<UTC>.json`` (``--out``) and prints a summary per epoch.

    .venv/bin/python -m benchmarks.bench_heap --data-dir DIR --dataset NAME --genome G.json [--epochs 4]
        [--dense-max-mib N] [--threads 1] [--batch 64]
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import os
import sys
from pathlib import Path
from typing import Any

from benchmarks.inprocess import results_path
from benchmarks.records import provenance, write_results

NAME = "heap"
FIELDS = ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in FIELDS]


def _mallinfo() -> Any:
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.mallinfo2.restype = _MallInfo2
    return libc.mallinfo2


def sample(mallinfo: Any) -> dict[str, int]:
    """KiB: VmRSS, RssAnon, RssFile, the heap's size, the bytes in use in it, and in mmap'd blocks."""
    status = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "RssAnon", "RssFile"):
            status[key] = int(value.split()[0])
    info = mallinfo()
    return {"vm_rss_kib": status["VmRSS"], "rss_anon_kib": status["RssAnon"], "rss_file_kib": status["RssFile"],
            "heap_kib": info.arena >> 10, "heap_in_use_kib": info.uordblks >> 10, "mmapped_kib": info.hblkhd >> 10}


def run(args: argparse.Namespace) -> dict[str, Any]:
    os.environ["AFFNAS_DATA_DIR"] = str(args.data_dir)
    os.environ.setdefault("AFFNAS_DATABASE_URL", f"sqlite:///{args.data_dir / 'affnas.sqlite3'}")
    import torch

    from core.datasets.catalog import get_dataset
    from core.settings import get_settings
    from search_space.build import build_model
    from search_space.genome import Genome
    from worker import allocator, tensor_data
    from worker.training import make_optimizer, make_train_step, predict, prepared_splits

    settings = get_settings()
    allocator.configure(settings.worker_keep_freed_memory)
    torch.set_num_threads(args.threads)
    if args.dense_max_mib is not None:
        tensor_data.DENSE_MAX_BYTES = args.dense_max_mib << 20
    mallinfo = _mallinfo()
    spec = get_dataset(args.dataset, settings.datasets_dir, every_team=True)
    genome = Genome.from_dict(json.loads(args.genome.read_text()))
    before = sample(mallinfo)
    _, train, val = prepared_splits(spec, genome.input_size, settings.cache_dir, 0, 0.15)
    record: dict[str, Any] = {"n_train": len(train), "n_val": len(val), "train_dense": train.dense,
                              "val_dense": val.dense, "before_splits": before, "after_splits": sample(mallinfo)}
    torch.manual_seed(0)
    model = build_model(genome, channels_last=True)
    step = make_train_step(model, make_optimizer(model, 1e-3))
    generator = torch.Generator().manual_seed(0)
    epochs = []
    for _ in range(args.epochs):
        order = torch.randperm(len(train), generator=generator)
        steps = []
        for b in range(len(train) // args.batch):
            step(*train.batch(order[b * args.batch : (b + 1) * args.batch]))
            steps.append(sample(mallinfo))
        predict(model, val)
        epochs.append({"steps": steps, "after_validation": sample(mallinfo)})
    record["epochs"] = epochs
    return record


def summary(record: dict[str, Any]) -> list[str]:
    lines = [f"train {record['n_train']} ({'dense' if record['train_dense'] else 'per batch'}), val "
             f"{record['n_val']} ({'dense' if record['val_dense'] else 'per batch'})"]
    for n, epoch in enumerate(record["epochs"], start=1):
        steps, after = epoch["steps"], epoch["after_validation"]
        grew = [i for i in range(1, len(steps)) if steps[i]["vm_rss_kib"] > steps[i - 1]["vm_rss_kib"] + 1024]
        lines.append(
            f"epoch {n}: VmRSS {steps[0]['vm_rss_kib'] >> 10} -> {steps[-1]['vm_rss_kib'] >> 10} MiB "
            f"(steps of more than 1 MiB after batches {grew}), heap {steps[0]['heap_kib'] >> 10} -> "
            f"{steps[-1]['heap_kib'] >> 10} MiB, in use {steps[0]['heap_in_use_kib'] >> 10} -> "
            f"{steps[-1]['heap_in_use_kib'] >> 10} MiB; after validation VmRSS {after['vm_rss_kib'] >> 10} MiB")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--data-dir", type=Path, required=True, help="a data directory whose cache holds the dataset")
    p.add_argument("--dataset", required=True)
    p.add_argument("--genome", type=Path, required=True)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--dense-max-mib", type=int, default=None)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    out = results_path(args.out, NAME)
    record = provenance(NAME, ["python", "-m", "benchmarks.bench_heap"])
    record["settings"] = {"dataset": args.dataset, "genome": json.loads(args.genome.read_text()),
                          "epochs": args.epochs, "dense_max_mib": args.dense_max_mib, "threads": args.threads,
                          "batch": args.batch, "nice": os.nice(0)}
    record.update(run(args))
    record["load_average_at_end"] = list(os.getloadavg())
    write_results(out, record)
    print("\n".join(summary(record)))
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
