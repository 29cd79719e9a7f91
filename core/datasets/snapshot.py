"""A dataset's snapshot fingerprint: what a search recorded it trains on, checked by every worker (torch-free).

The fingerprint (64 hex digits of sha256) names the data a job would train on, the same on
every machine that holds the same data:

- ``synthetic``: sha256 of the generator's version
  (:data:`core.datasets.catalog.SYNTHETIC_GENERATOR_VERSION`) and the dataset's options; no files.
- A dataset on disk (``umd``, ``iit_aff``, ``folder``): sha256 of its kind and the sorted
  list of ``(path relative to the dataset's root, size, sha256 of the content)`` of every
  file its layout reads (:func:`core.datasets.layouts.list_sources`: each source image, its label
  file and IIT-AFF's boxes file, those that exist). Other files under the root (UMD's depth
  images, a README) are not read by training and do not count. Absolute paths and
  modification times do not count either: a copy elsewhere, with other mtimes, has the
  same fingerprint.

Hashing every file of a large dataset is slow (UMD: tens of thousands of files), so each
machine caches the answer under its cache directory, ``<cache_dir>/snapshots/<name>.json``,
keyed by a cheap *stamp*: sha256 of the same files' ``(relative path, size, mtime_ns)``,
which takes a directory listing and one ``stat`` per file. The content is hashed again only
when the stamp changed (a file added, removed, renamed, resized or touched), under a lock
so that the workers of one host hash it once. Within a process the answer is also kept in
memory per ``(name, stamp)``.

:func:`check_snapshot` is the worker's guard: a job refuses its dataset, with
:class:`SnapshotMismatch` naming both fingerprints and what to do, when its local copy is
not the snapshot the search recorded.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import uuid
from dataclasses import dataclass
from pathlib import Path

from core.datasets.catalog import SYNTHETIC_GENERATOR_VERSION, DatasetSpec
from core.datasets.layouts import DatasetError, list_sources

log = logging.getLogger(__name__)

SNAPSHOT_VERSION = 1
"""Part of every fingerprint: bump it when what is hashed changes (every recorded snapshot then mismatches)."""
CACHE_SUBDIR = "snapshots"
_CHUNK = 1 << 20

hashes_in_process = 0
"""How many times this process hashed a dataset's file contents: tests read it to prove the cache is used."""
_memo: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class DatasetFile:
    rel: str
    path: Path
    size: int
    mtime_ns: int


class SnapshotMismatch(ValueError):
    """The worker's copy of a dataset is not the snapshot its search recorded; the message says what to do."""


def dataset_snapshot(spec: DatasetSpec, cache_dir: Path | None = None) -> str:
    """The fingerprint of ``spec`` as this machine holds it.

    With ``cache_dir``, the answer is cached per stamp (in this process and in
    ``<cache_dir>/snapshots/``); without it, a dataset on disk is hashed on every call.

    Raises :class:`core.datasets.layouts.DatasetError` naming the directory when a dataset on disk
    cannot be listed (a missing root or layout directory, no images).
    """
    if spec.kind == "synthetic":
        return _digest({"version": SNAPSHOT_VERSION, "kind": spec.kind, "generator": SYNTHETIC_GENERATOR_VERSION,
                        "options": spec.options})
    files = dataset_files(spec)
    if cache_dir is None:
        return _hash_files(spec.kind, files)
    stamp = _digest({"version": SNAPSHOT_VERSION, "kind": spec.kind,
                     "files": [[f.rel, f.size, f.mtime_ns] for f in files]})
    known = _memo.get((spec.name, stamp))
    if known is None:
        known = _memo[(spec.name, stamp)] = _cached(spec, files, stamp, cache_dir)
    return known


def cached_snapshot(spec: DatasetSpec, cache_dir: Path) -> str | None:
    """:func:`dataset_snapshot` with its cache, or ``None`` (logged) when this machine cannot list or read the files."""
    try:
        return dataset_snapshot(spec, cache_dir)
    except (DatasetError, OSError) as exc:
        log.warning("dataset %s: no snapshot (%s)", spec.name, exc)
        return None


def dataset_files(spec: DatasetSpec) -> list[DatasetFile]:
    """Every file the layout of ``spec`` reads, with its size and mtime, by relative path."""
    sources = list_sources(spec.kind, spec.path)
    root = spec.path
    assert root is not None  # list_sources refused a dataset without a path
    found: dict[str, DatasetFile] = {}
    for source in sources:
        for path in (source.image, source.label, source.boxes):
            if path is None:
                continue
            rel = path.relative_to(root).as_posix()
            if rel in found:
                continue
            try:
                st = path.stat()
            except (FileNotFoundError, NotADirectoryError):
                continue  # an optional label or boxes file that is not there (the loader skips or does without)
            found[rel] = DatasetFile(rel, path, st.st_size, st.st_mtime_ns)
    return [found[rel] for rel in sorted(found)]


def check_snapshot(spec: DatasetSpec, recorded: str | None, cache_dir: Path | None) -> None:
    """Nothing when ``recorded`` is ``None`` (not recorded: not checked) or this machine's copy matches it.

    Otherwise :class:`SnapshotMismatch` naming the dataset, both fingerprints and what to do.
    """
    if recorded is None:
        return
    local = dataset_snapshot(spec, cache_dir)
    if local == recorded:
        return
    if spec.kind == "synthetic":
        copy = (f"the worker's synthetic dataset {spec.name} (generator version {SYNTHETIC_GENERATOR_VERSION}, "
                f"snapshot {local})")
        todo = ("run the same affnas version on the worker as on the API (the synthetic generator differs), "
                "then submit the search again")
    else:
        copy = f"the worker's copy of dataset {spec.name} ({spec.path}, snapshot {local})"
        todo = ("sync the files to this machine (the same relative paths and contents as on the machine the "
                "search was submitted on) and submit the search again; if the dataset was changed on purpose, "
                "submit a new search, which records it as it is now")
    raise SnapshotMismatch(f"{copy} does not match the snapshot the search recorded ({recorded}); {todo}")


# -- hashing and the per-machine cache ---------------------------------------------------------
def _digest(payload: object) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _hash_files(kind: str, files: list[DatasetFile]) -> str:
    global hashes_in_process
    hashes_in_process += 1
    entries = []
    for f in files:
        sha = hashlib.sha256()
        size = 0
        with open(f.path, "rb") as handle:
            while chunk := handle.read(_CHUNK):
                sha.update(chunk)
                size += len(chunk)
        entries.append([f.rel, size, sha.hexdigest()])
    return _digest({"version": SNAPSHOT_VERSION, "kind": kind, "files": entries})


def _cache_file(cache_dir: Path, name: str) -> Path:
    return cache_dir / CACHE_SUBDIR / f"{name}.json"


def _read_cache(path: Path, stamp: str) -> str | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(data, dict) and data.get("stamp") == stamp and isinstance(data.get("snapshot"), str):
        return str(data["snapshot"])
    return None


def _cached(spec: DatasetSpec, files: list[DatasetFile], stamp: str, cache_dir: Path) -> str:
    """The snapshot cached for ``stamp``, or hashed now (once per host: under the cache file's lock) and cached."""
    path = _cache_file(cache_dir, spec.name)
    found = _read_cache(path, stamp)
    if found is not None:
        return found
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 - held for the whole hash
    except OSError as exc:  # a read-only cache: hash without caching
        log.warning("dataset %s: cannot cache its snapshot under %s (%s)", spec.name, path.parent, exc)
        return _hash_files(spec.kind, files)
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        found = _read_cache(path, stamp)  # another process hashed it while we waited
        if found is not None:
            return found
        snapshot = _hash_files(spec.kind, files)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
        tmp.write_text(json.dumps({"version": SNAPSHOT_VERSION, "stamp": stamp, "snapshot": snapshot,
                                   "root": str(spec.path), "files": len(files)}) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    return snapshot
