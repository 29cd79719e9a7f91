"""A worker's copy of a search's dataset: its own, or fetched from the API by the snapshot the search recorded.

Before a job trains (:func:`worker.tasks._train`), :func:`dataset_to_train` decides which copy
of the task's dataset it trains on:

- the copy at the dataset's path, when it is at the recorded snapshot (or nothing was
  recorded, or the dataset is ``synthetic``, which has no files): as before;
- otherwise ``<data dir>/fetched/<snapshot>/``, when it already holds the snapshot;
- otherwise, with ``AFFNAS_API_URL`` and ``AFFNAS_WORKER_TOKEN`` set, that directory fetched
  now from ``GET /api/v1/worker/datasets/<snapshot>``: the tar streams into a temporary
  directory beside it (:func:`core.datasets.transfer.extract_tar`: no absolute path, ``..``
  or link), its fingerprint is taken with the dataset's kind, and only when it is the
  snapshot asked for is the directory renamed into place; otherwise it is deleted and the job
  fails, training nothing. One download per host: the workers of a machine take
  ``<data dir>/fetched/<snapshot>.lock`` in turn, and one that waited finds the directory done.

Without the two settings a missing or different copy fails the job as before
(:func:`core.datasets.snapshot.check_snapshot`), its reason naming them as the way out.
"""

from __future__ import annotations

import fcntl
import io
import logging
import os
import shutil
import tarfile
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import httpx
from typing_extensions import Buffer

from core.datasets.archives import ArchiveError
from core.datasets.catalog import SYNTHETIC, DatasetSpec
from core.datasets.layouts import DatasetError
from core.datasets.snapshot import SnapshotMismatch, cached_snapshot, check_snapshot, dataset_snapshot
from core.datasets.transfer import BYTES_HEADER, URL_PATH, extract_tar
from core.settings import Settings

log = logging.getLogger(__name__)

TIMEOUT = httpx.Timeout(30.0, read=600.0)
"""Seconds to connect, and to wait for each chunk (the API may first hash a large dataset it has not cached)."""
CHUNK_BYTES = 1 << 20
HOW_TO_FETCH = ("; or give this worker AFFNAS_API_URL (the API's address) and AFFNAS_WORKER_TOKEN "
                "(`affnas worker-token create` on the API's machine) to let it fetch the snapshot from the API")


class DatasetFetchError(RuntimeError):
    """The dataset could not be fetched, or what came is not the snapshot: the job fails, nothing was trained."""


@dataclass(frozen=True)
class FetchSource:
    """The API a worker fetches from, and its credential there."""

    api_url: str
    token: str

    @classmethod
    def of(cls, settings: Settings) -> FetchSource | None:
        """From ``AFFNAS_API_URL`` and ``AFFNAS_WORKER_TOKEN``; ``None`` when neither is set.

        Raises :class:`DatasetFetchError` naming the one that is missing when only one is set.
        """
        token = settings.worker_token.get_secret_value() if settings.worker_token is not None else ""
        if not settings.api_url and not token:
            return None
        if not settings.api_url or not token:
            given, missing = ("AFFNAS_WORKER_TOKEN", "AFFNAS_API_URL") if token else ("AFFNAS_API_URL",
                                                                                      "AFFNAS_WORKER_TOKEN")
            raise DatasetFetchError(f"this worker has {given} but no {missing}: it needs both to fetch a dataset "
                                    "from the API; nothing was trained")
        return cls(settings.api_url.rstrip("/"), token)

    def url(self, snapshot: str) -> str:
        return self.api_url + URL_PATH.format(snapshot=snapshot)


def dataset_to_train(settings: Settings, spec: DatasetSpec, recorded: str | None) -> DatasetSpec:
    """The copy of ``spec`` a job trains on: its own when it is at ``recorded``, else the fetched one (see above).

    Raises :class:`DatasetFetchError` when a fetch fails or brings other files, and without a
    source to fetch from what :func:`core.datasets.snapshot.check_snapshot` raises for the
    copy at the dataset's path, with :data:`HOW_TO_FETCH` added.
    """
    if spec.kind == SYNTHETIC or recorded is None or _holds(spec, recorded, settings):
        return spec
    target = settings.fetched_dir / recorded
    fetched = replace(spec, path=target)
    if _holds(fetched, recorded, settings):
        return fetched
    source = FetchSource.of(settings)
    if source is None:
        _refuse_without_fetch(spec, recorded, settings)
        return spec  # the copy became the snapshot meanwhile
    with _host_lock(settings.fetched_dir, recorded):
        if _holds(fetched, recorded, settings):  # another worker of this machine fetched it while this one waited
            log.info("dataset %s: snapshot %s was fetched by another worker of this machine", spec.name, recorded)
            return fetched
        _download(source, spec, recorded, target, settings)
    return fetched


def _holds(spec: DatasetSpec, recorded: str, settings: Settings) -> bool:
    """Whether the files at ``spec.path`` are at snapshot ``recorded`` (``False`` when there are none)."""
    if spec.path is None or not spec.path.is_dir():
        return False
    return cached_snapshot(spec, settings.cache_dir) == recorded


def _refuse_without_fetch(spec: DatasetSpec, recorded: str, settings: Settings) -> None:
    try:
        check_snapshot(spec, recorded, settings.cache_dir)
    except SnapshotMismatch as exc:
        raise SnapshotMismatch(f"{exc}{HOW_TO_FETCH}") from None
    except DatasetError as exc:
        raise DatasetError(f"{exc}{HOW_TO_FETCH}") from None


@contextmanager
def _host_lock(fetched_dir: Path, snapshot: str) -> Iterator[None]:
    """``<fetched_dir>/<snapshot>.lock``, held exclusively (the workers of one machine wait for each other)."""
    fetched_dir.mkdir(parents=True, exist_ok=True)
    with open(fetched_dir / f"{snapshot}.lock", "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("snapshot %s: waiting for another worker of this machine to fetch it", snapshot)
            fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _download(source: FetchSource, spec: DatasetSpec, snapshot: str, dest: Path, settings: Settings) -> None:
    """Fetch ``snapshot``'s files into ``dest`` (replacing what is there) once their fingerprint is checked."""
    url = source.url(snapshot)
    what = f"dataset {spec.name} (snapshot {snapshot}) from {url}"
    partial = Path(tempfile.mkdtemp(prefix=f".partial-{snapshot[:12]}-", dir=dest.parent))
    started = time.monotonic()
    try:
        files, size = _stream_into(source, url, what, partial)
        try:
            got = dataset_snapshot(replace(spec, path=partial), settings.cache_dir)
        except DatasetError as exc:
            got = f"not a {spec.kind} dataset: {exc}"
        if got != snapshot:
            raise DatasetFetchError(f"the download of dataset {spec.name} does not match snapshot {snapshot} "
                                    f"(got {got}): nothing was trained")
        _put_in_place(partial, dest)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    log.info("dataset %s: fetched snapshot %s (%d files, %d bytes) in %.1f s into %s", spec.name, snapshot, files,
             size, time.monotonic() - started, dest)


def _stream_into(source: FetchSource, url: str, what: str, partial: Path) -> tuple[int, int]:
    """The tar at ``url`` unpacked into ``partial``: ``(files, bytes)``; :class:`DatasetFetchError` on any failure."""
    headers = {"Authorization": f"Bearer {source.token}"}
    try:
        with httpx.stream("GET", url, headers=headers, timeout=TIMEOUT) as response:
            if response.status_code != httpx.codes.OK:
                response.read()
                raise DatasetFetchError(f"fetching {what}: {response.status_code} {_detail(response)}; "
                                        "nothing was trained")
            declared = _declared_bytes(response, what)
            return extract_tar(io.BufferedReader(_ChunkReader(response.iter_bytes(CHUNK_BYTES))), partial, declared)
    except httpx.HTTPError as exc:
        raise DatasetFetchError(f"fetching {what}: {type(exc).__name__}: {exc or 'no answer'}; "
                                "nothing was trained") from None
    except ArchiveError as exc:
        raise DatasetFetchError(f"fetching {what}: the download was refused ({exc}); nothing was trained") from None
    except (tarfile.TarError, EOFError) as exc:
        raise DatasetFetchError(f"fetching {what}: the download is not a whole tar ({exc}); "
                                "nothing was trained") from None


def _declared_bytes(response: httpx.Response, what: str) -> int:
    value = response.headers.get(BYTES_HEADER, "")
    if not value.isdigit():
        raise DatasetFetchError(f"fetching {what}: the answer has no {BYTES_HEADER} header (is AFFNAS_API_URL an "
                                "affnas API?); nothing was trained")
    return int(value)


def _detail(response: httpx.Response) -> str:
    """The server's ``detail``, or the start of its answer."""
    try:
        detail = response.json().get("detail")
    except (ValueError, AttributeError):
        detail = None
    return str(detail) if detail else (response.text[:200] or response.reason_phrase)


def _put_in_place(partial: Path, dest: Path) -> None:
    """Rename ``partial`` to ``dest``; a ``dest`` already there (a copy no longer at its snapshot) is removed."""
    if dest.exists():
        stale = dest.with_name(f".stale-{dest.name}-{os.getpid()}")
        os.rename(dest, stale)
        shutil.rmtree(stale, ignore_errors=True)
    os.rename(partial, dest)


class _ChunkReader(io.RawIOBase):
    """A readable file over an iterator of byte chunks (an HTTP body as it arrives)."""

    def __init__(self, chunks: Iterator[bytes]) -> None:
        self._chunks = chunks
        self._buffer = b""

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Buffer, /) -> int:
        target = memoryview(buffer).cast("B")
        while not self._buffer:
            chunk = next(self._chunks, None)
            if chunk is None:
                return 0
            self._buffer = chunk
        count = min(len(target), len(self._buffer))
        target[:count] = self._buffer[:count]
        self._buffer = self._buffer[count:]
        return count
