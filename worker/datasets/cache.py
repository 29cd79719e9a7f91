"""The on-disk cache of decoded pools, shared by every worker of a host.

One directory per (dataset name, spec fingerprint) for the source pool, and one per
(dataset name, spec fingerprint, input size) for the pools derived from it, under ``cache_dir``::

    <cache_dir>/<name>-<fingerprint>-source/       (decoded from the files, once)
    <cache_dir>/<name>-<fingerprint>-s<input_size>/ (resized from the source pool)
        images.npy  masks.npy  groups.npy  meta.json

The fingerprint hashes the dataset kind, path, options, :data:`CACHE_VERSION` (and the
synthetic generator's version), and the
modification times of the dataset's top two directory levels (adding or removing
files changes them; editing a file in place does not: delete the cache directory then).

A pool is built at most once: the builder holds an exclusive ``fcntl.flock`` on
``<key>.lock``, writes into a private temporary directory, and renames it into place.
A rename is atomic, so a cache directory that exists is complete; readers that find it
never take the lock and map the arrays with ``mmap_mode="r"``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from core.datasets.catalog import DatasetSpec
from worker.datasets import synthetic
from worker.datasets.pool import Pool

CACHE_VERSION = 2
ARRAYS: tuple[str, ...] = ("images", "masks", "groups")

builds_in_process = 0
"""How many source pools this process has decoded from a dataset's files — tests read it to prove reuse."""


def spec_fingerprint(spec: DatasetSpec) -> str:
    payload: dict[str, Any] = {
        "version": CACHE_VERSION,
        "kind": spec.kind,
        "path": str(spec.path.resolve()) if spec.path else None,
        "options": spec.options,
        "stamp": _dir_stamp(spec.path) if spec.path else None,
        "generator": synthetic.GENERATOR_VERSION if spec.kind == "synthetic" else None,
    }
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _dir_stamp(root: Path) -> list[tuple[str, int]]:
    if not root.is_dir():
        return []
    stamp = [(".", root.stat().st_mtime_ns)]
    for child in sorted(root.iterdir()):
        if child.is_dir():
            stamp.append((child.name, child.stat().st_mtime_ns))
            grandchildren = (g for g in sorted(child.iterdir()) if g.is_dir())
            stamp.extend((f"{child.name}/{g.name}", g.stat().st_mtime_ns) for g in grandchildren)
    return stamp


def sized_pool_key(spec: DatasetSpec, input_size: int) -> str:
    return f"{spec.name}-{spec_fingerprint(spec)}-s{input_size}"


def source_pool_key(spec: DatasetSpec) -> str:
    return f"{spec.name}-{spec_fingerprint(spec)}-source"


def load_or_build(cache_dir: Path, key: str, build: Callable[[], Pool], decodes: bool = True) -> tuple[Pool, bool]:
    """The cached pool under ``key``, building it under the lock if absent; returns (pool, built_here).

    ``decodes``: building it reads the dataset's files (counted in :data:`builds_in_process`).
    """
    final = cache_dir / key
    if final.is_dir():
        return read_pool(final), False
    cache_dir.mkdir(parents=True, exist_ok=True)
    with open(cache_dir / f"{key}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if final.is_dir():  # another process built it while we waited
                return read_pool(final), False
            pool = build()
            if decodes:
                global builds_in_process
                builds_in_process += 1
            _write_pool(cache_dir, final, pool)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return read_pool(final), True


def _write_pool(cache_dir: Path, final: Path, pool: Pool) -> None:
    tmp = cache_dir / f".{final.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        for name in ARRAYS:
            with open(tmp / f"{name}.npy", "wb") as f:
                np.save(f, np.ascontiguousarray(getattr(pool, name)))
                f.flush()
                os.fsync(f.fileno())
        meta = {
            "version": CACHE_VERSION,
            "group_names": list(pool.group_names),
            "n_test": pool.n_test,
            "skipped": pool.skipped,
            "empty_masks": pool.empty_masks,
            "skipped_examples": list(pool.skipped_examples),
        }
        (tmp / "meta.json").write_text(json.dumps(meta), encoding="utf-8")
        os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def read_pool(directory: Path) -> Pool:
    meta = json.loads((directory / "meta.json").read_text(encoding="utf-8"))
    arrays = {name: np.load(directory / f"{name}.npy", mmap_mode="r") for name in ARRAYS}
    return Pool(
        images=arrays["images"],
        masks=arrays["masks"],
        groups=np.asarray(arrays["groups"]),
        group_names=tuple(meta["group_names"]),
        n_test=int(meta["n_test"]),
        skipped=int(meta["skipped"]),
        empty_masks=int(meta["empty_masks"]),
        skipped_examples=tuple(meta["skipped_examples"]),
    )
