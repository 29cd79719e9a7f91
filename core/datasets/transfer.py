"""A dataset's files as they travel from the API to a worker: a deterministic, uncompressed tar (torch-free).

The API writes (:func:`tar_chunks`) exactly the files a snapshot fingerprints
(:func:`core.datasets.snapshot.dataset_files`), in their sorted order, each under its path
relative to the dataset's root, as a regular file of mode 0644, owner 0 and mtime 0: the
same files make the same bytes on every machine. It streams them chunk by chunk (no file is
held whole in memory) and knows the archive's length before the first byte
(:func:`tar_length`), so the answer has a ``Content-Length``.

A worker reads the stream (:func:`extract_tar`) member by member into an empty directory it
owns: only regular files (and directories) whose names stay inside it
(:func:`core.datasets.archives.member_parts`: no absolute path, no ``..``), never a link or
a device, each created exclusively without following links, and no more bytes than the API
declared. Whether the files are the snapshot asked for is the worker's fingerprint check,
not this module's.
"""

from __future__ import annotations

import os
import tarfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Literal

from core.datasets.archives import ArchiveError, member_parts
from core.datasets.snapshot import DatasetFile

ROUTE = "/worker/datasets/{snapshot}"
"""The route a worker fetches a snapshot's files from, under the API's prefix (``/api/v1``)."""
URL_PATH = "/api/v1" + ROUTE
FILES_HEADER = "X-Affnas-Files"
"""How many files the tar holds."""
BYTES_HEADER = "X-Affnas-Bytes"
"""How many bytes of file content the tar holds (headers and padding not counted)."""
DATASET_HEADER = "X-Affnas-Dataset"
"""The name of the dataset the API served the snapshot from."""
MEDIA_TYPE = "application/x-tar"
BLOCK_BYTES = tarfile.BLOCKSIZE
RECORD_BYTES = tarfile.RECORDSIZE
CHUNK_BYTES = 1 << 20
_FORMAT: Literal[0, 1, 2] = tarfile.PAX_FORMAT


class DatasetChanged(OSError):
    """A file changed size while the API streamed it: the stream stops (the worker's download then fails)."""


def _header(file: DatasetFile) -> bytes:
    info = tarfile.TarInfo(file.rel)
    info.size = file.size
    info.mtime = 0
    info.mode = 0o644
    info.uid = info.gid = 0
    info.uname = info.gname = ""
    return info.tobuf(_FORMAT, "utf-8", "surrogateescape")


def _padding(size: int) -> int:
    return -size % BLOCK_BYTES


def _end(length: int) -> int:
    """Bytes of the end-of-archive marker (two zero blocks) and of zeros up to a whole record, after ``length``."""
    return 2 * BLOCK_BYTES + -(length + 2 * BLOCK_BYTES) % RECORD_BYTES


def tar_length(files: Sequence[DatasetFile]) -> int:
    """The length in bytes of :func:`tar_chunks` of ``files``."""
    length = sum(len(_header(f)) + f.size + _padding(f.size) for f in files)
    return length + _end(length)


def tar_chunks(files: Sequence[DatasetFile], chunk_bytes: int = CHUNK_BYTES) -> Iterator[bytes]:
    """The tar of ``files``, in chunks of at most ``chunk_bytes`` of file content (plus a header).

    Raises :class:`DatasetChanged` when a file holds other than the size it was listed with.
    """
    length = 0
    for file in files:
        header = _header(file)
        yield header
        yield from _content(file, chunk_bytes)
        pad = _padding(file.size)
        if pad:
            yield bytes(pad)
        length += len(header) + file.size + pad
    yield bytes(_end(length))


def _content(file: DatasetFile, chunk_bytes: int) -> Iterator[bytes]:
    left = file.size
    with open(file.path, "rb") as handle:
        while left:
            chunk = handle.read(min(chunk_bytes, left))
            if not chunk:
                raise DatasetChanged(f"{file.rel}: shorter than the {file.size} bytes it was listed with")
            left -= len(chunk)
            yield chunk
        if handle.read(1):
            raise DatasetChanged(f"{file.rel}: longer than the {file.size} bytes it was listed with")


def extract_tar(stream: IO[bytes], dest: Path, max_bytes: int) -> tuple[int, int]:
    """Unpack the tar read from ``stream`` into the empty directory ``dest``; ``(files, bytes)`` written.

    Raises :class:`core.datasets.archives.ArchiveError` naming the member on an unsafe one (a
    name outside ``dest``, a link, a device, a name taken twice) or when the files hold more
    than ``max_bytes`` in all; ``dest`` may then hold part of the tree (the caller removes it).
    A stream that is not a tar, or ends early, raises :class:`tarfile.TarError` or ``EOFError``.
    """
    files = written = 0
    with tarfile.open(fileobj=stream, mode="r|") as archive:
        for info in archive:
            parts = _checked(info)
            if parts is None:
                continue
            path = dest.joinpath(*parts)
            if info.isdir():
                path.mkdir(mode=0o755, parents=True, exist_ok=True)
                continue
            if written + info.size > max_bytes:
                raise ArchiveError(f"the download holds more than the {max_bytes} bytes the API declared", info.name)
            source = archive.extractfile(info)
            if source is None:  # cannot happen for a regular file; kept as a backstop
                raise ArchiveError("has no data", info.name)
            written += _write(path, source, info.name)
            files += 1
    return files, written


def _checked(info: tarfile.TarInfo) -> tuple[str, ...] | None:
    """The member's path parts, or ``None`` to skip it; :class:`ArchiveError` for anything but a file or directory."""
    if info.issym() or info.islnk():
        raise ArchiveError(f"a link to {info.linkname!r} (a dataset download holds only files)", info.name)
    if not (info.isreg() or info.isdir()) or info.issparse():
        raise ArchiveError(f"a member of type {info.type!r} (a dataset download holds only files)", info.name)
    return member_parts(info.name)


def _write(path: Path, source: IO[bytes], name: str) -> int:
    path.parent.mkdir(mode=0o755, parents=True, exist_ok=True)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    except FileExistsError:
        raise ArchiveError("a duplicate name (another member already took this path)", name) from None
    written = 0
    with os.fdopen(fd, "wb") as out, source:
        while chunk := source.read(CHUNK_BYTES):
            out.write(chunk)
            written += len(chunk)
    return written
