"""A team's dataset, from an uploaded archive to a catalog entry only that team sees (``POST /datasets``).

:func:`add_uploaded_dataset` unpacks the archive (:mod:`core.datasets.archives`) into a staging
directory ``<datasets dir>/.staging-<random>/``, finds the dataset's root in it (the
archive's top, or its single top-level directory), checks the tree
(:mod:`core.datasets.check`), writes the manifest (``team_id``, ``counts``,
``class_balance``) and renames the staging directory to ``<datasets dir>/<name>/``, the
name checked free again under a lock on the datasets directory. On any failure the staging
directory is removed: a refused upload leaves nothing on disk. The uploaded bytes
themselves wait in :func:`upload_file`, a temporary file in the datasets directory that is
always removed. Names starting with ``.`` are never catalog names, so neither is listed.
Given the cache directory, it also hashes the registered files into the snapshot cache
(:mod:`core.datasets.snapshot`), so that the first search on the dataset need not.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from core.datasets.archives import UnpackLimits, unpack
from core.datasets.catalog import (
    BUILTIN,
    CatalogEntry,
    CatalogError,
    check_name,
    name_taken,
    read_entry,
    write_manifest,
)
from core.datasets.check import check_dataset
from core.datasets.snapshot import cached_snapshot

UPLOAD_KINDS: tuple[str, ...] = ("umd", "iit_aff", "folder")
_LAYOUT_TOP = {"umd": "tools", "iit_aff": "rgb", "folder": "images"}
"""A directory at a layout's root: where it is not at the archive's top, the single top-level directory is tried."""


class DatasetExists(Exception):
    """The name is taken (a built-in dataset, or any team's)."""

    def __init__(self, name: str) -> None:
        self.name = name
        super().__init__(f"name: a dataset named {name!r} already exists; choose another name")


@contextmanager
def upload_file(datasets_dir: Path) -> Iterator[Path]:
    """A new empty file ``<datasets_dir>/.upload-<random>`` for the archive's bytes, removed at the end."""
    datasets_dir.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=".upload-", dir=datasets_dir)
    os.close(fd)
    try:
        yield Path(name)
    finally:
        Path(name).unlink(missing_ok=True)


def check_upload_request(name: str, kind: str, datasets_dir: Path) -> None:
    """The request's name and kind, before its archive is read: :class:`CatalogError` or :class:`DatasetExists`."""
    try:
        check_name(name)
    except CatalogError:
        if name in BUILTIN:
            raise DatasetExists(name) from None
        raise
    if kind not in UPLOAD_KINDS:
        raise CatalogError(f"kind: must be one of {', '.join(UPLOAD_KINDS)} (got {kind!r})")
    if name_taken(name, datasets_dir):
        raise DatasetExists(name)


def add_uploaded_dataset(
    archive: Path, *, name: str, kind: str, team_id: int, datasets_dir: Path, limits: UnpackLimits,
    cache_dir: Path | None = None,
) -> CatalogEntry:
    """Unpack, check and register ``archive`` as the dataset ``name`` of team ``team_id``.

    Raises :class:`CatalogError` (name, kind), :class:`DatasetExists`,
    :class:`core.datasets.archives.ArchiveError` (a member refused) or
    :class:`core.datasets.check.DatasetProblems` (the tree is not a usable ``kind`` dataset),
    leaving nothing behind. With ``cache_dir``, the new dataset's snapshot is cached there.
    """
    check_upload_request(name, kind, datasets_dir)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=datasets_dir))
    try:
        staging.chmod(0o755)  # mkdtemp's 0o700 would hide the files from a worker running as another user
        unpack(archive, staging, limits)
        root = dataset_root(kind, staging)
        stats = check_dataset(kind, root, names_from=staging)
        manifest: dict[str, Any] = {
            "kind": kind, "path": None if root == staging else root.relative_to(staging).as_posix(), "options": {},
            "team_id": team_id, "counts": stats.counts, "class_balance": stats.class_balance,
        }
        write_manifest(staging, manifest)
        final = _commit(staging, datasets_dir / name)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    entry = read_entry(final)
    if cache_dir is not None:
        cached_snapshot(entry.spec, cache_dir)  # hashed now, while its files are fresh in memory, not by a search
    return entry


def dataset_root(kind: str, top: Path) -> Path:
    """``top``, or its single directory when the layout's first directory is not at ``top`` (a wrapped archive)."""
    if (top / _LAYOUT_TOP[kind]).is_dir():
        return top
    entries = [p for p in top.iterdir() if not p.name.startswith(".")]
    if len(entries) == 1 and entries[0].is_dir() and (entries[0] / _LAYOUT_TOP[kind]).is_dir():
        return entries[0]
    return top


def _commit(staging: Path, final: Path) -> Path:
    """Rename ``staging`` to ``final`` unless the name was taken meanwhile (checked under a lock)."""
    fd = os.open(final.parent, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        if final.exists():
            raise DatasetExists(final.name)
        os.rename(staging, final)
    finally:
        os.close(fd)  # closing releases the lock
    return final
