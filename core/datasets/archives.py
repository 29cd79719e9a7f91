"""Unpacking an untrusted ``.zip`` or ``.tar.gz`` into a directory, member by member, within limits.

Every member is checked before anything is written: its name must stay inside the
destination (no absolute path, no ``..``, no backslash or NUL, no name that another
member already took), it must be a regular file or a directory (no symbolic or hard
link, device, FIFO or sparse file), and the sizes the archive declares must fit the
:class:`UnpackLimits`. Then the members are written by this module alone (never by
``zipfile``/``tarfile`` extraction): files are created exclusively, without following
links, and the bytes really decompressed are counted as they are written, so an archive
whose headers lie about its sizes (a zip bomb) is stopped at the limit all the same.
macOS metadata (``__MACOSX/``, ``._*``, ``.DS_Store``) is skipped.

The caller owns the destination: on :class:`ArchiveError` it may hold a partial tree,
which the caller removes (``core.datasets.upload`` unpacks into a staging directory).
"""

from __future__ import annotations

import os
import re
import stat
import tarfile
import zipfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import IO

CHUNK_BYTES = 1 << 20
RATIO_FLOOR_BYTES = 16 << 20
"""The ratio guard applies past this many unpacked bytes (tiny archives may compress as well as they like)."""
MAX_DEPTH = 32
MAX_NAME_BYTES = 255
_DRIVE = re.compile(r"^[A-Za-z]:")
_METADATA_DIRS = frozenset({"__MACOSX"})


@dataclass(frozen=True)
class UnpackLimits:
    """What one archive may unpack to: ``unpacked_bytes`` in all, ``members`` entries, ``member_bytes`` each,
    and at most ``ratio`` times the archive's own size (past :data:`RATIO_FLOOR_BYTES`)."""

    unpacked_bytes: int
    members: int
    member_bytes: int
    ratio: float


class ArchiveError(ValueError):
    """An archive refused; ``member`` names the offending member when there is one."""

    def __init__(self, message: str, member: str | None = None) -> None:
        self.member = member
        self.reason = message
        super().__init__(f"{member}: {message}" if member else message)


@dataclass(frozen=True)
class _Member:
    raw: str
    """The name as the archive spells it (for messages)."""
    parts: tuple[str, ...]
    is_dir: bool
    size: int


def archive_format(path: Path) -> str:
    """``"zip"`` or ``"tar.gz"``, from the file's first bytes; :class:`ArchiveError` otherwise."""
    with path.open("rb") as f:
        head = f.read(4)
    if head[:2] == b"\x1f\x8b":
        return "tar.gz"
    if head in (b"PK\x03\x04", b"PK\x05\x06"):
        return "zip"
    raise ArchiveError("the archive is neither a .zip nor a .tar.gz (judged by its first bytes)")


def unpack(archive: Path, dest: Path, limits: UnpackLimits) -> int:
    """Unpack ``archive`` (zip or tar.gz) into the empty directory ``dest``; the bytes written.

    Raises :class:`ArchiveError` naming the member (and what is wrong with it) on the first
    problem; ``dest`` may then hold part of the tree.
    """
    budget = _Budget(limits, archive.stat().st_size)
    try:
        if archive_format(archive) == "zip":
            _unpack_zip(archive, dest, limits, budget)
        else:
            _unpack_tar(archive, dest, limits, budget)
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, tarfile.TarError, EOFError, zlib.error, NotImplementedError,
            RuntimeError, ValueError) as exc:
        raise ArchiveError(f"the archive cannot be read ({exc})") from None
    except OSError as exc:
        if exc.filename is not None:  # a write failed on the server's side, not a bad archive
            raise
        raise ArchiveError(f"the archive cannot be read ({exc})") from None
    return budget.written


def _unpack_zip(archive: Path, dest: Path, limits: UnpackLimits, budget: _Budget) -> None:
    with zipfile.ZipFile(archive) as zf:
        checker = _Checker(limits, budget)
        members = [(checker.add(_zip_member(info)), info) for info in zf.infolist()]  # the central directory
        for member, info in members:
            if member is not None:
                _write(dest, member, partial(zf.open, info), budget)


def _unpack_tar(archive: Path, dest: Path, limits: UnpackLimits, budget: _Budget) -> None:
    with tarfile.open(archive, mode="r|gz") as tf:  # pass 1: every header, before writing anything
        checker = _Checker(limits, budget)
        for info in tf:  # a member's data is skipped (decompressed) only once its header passed
            checker.add(_tar_member(info))
    with tarfile.open(archive, mode="r|gz") as tf:  # pass 2: the same members, written
        for info in tf:
            member = _tar_member(info)
            if member is not None:
                _write(dest, member, partial(tf.extractfile, info), budget)


# -- members --------------------------------------------------------------------------------
def member_parts(raw: str) -> tuple[str, ...] | None:
    """The path parts of a member name, checked; ``None`` for a member to skip (metadata, the root itself)."""
    if "\x00" in raw:
        raise ArchiveError("a NUL character in the name", raw)
    if "\\" in raw:
        raise ArchiveError("a backslash in the name (members must use '/')", raw)
    if raw.startswith("/") or _DRIVE.match(raw):
        raise ArchiveError("an absolute path (members must be relative to the archive's top)", raw)
    parts = tuple(p for p in raw.split("/") if p not in ("", "."))
    if ".." in parts:
        raise ArchiveError("a '..' component would escape the archive's top", raw)
    if not parts:
        return None
    if len(parts) > MAX_DEPTH:
        raise ArchiveError(f"nested deeper than {MAX_DEPTH} directories", raw)
    if any(len(p.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES for p in parts):
        raise ArchiveError(f"a name component longer than {MAX_NAME_BYTES} bytes", raw)
    if parts[0] in _METADATA_DIRS or parts[-1] == ".DS_Store" or parts[-1].startswith("._"):
        return None
    return parts


def _zip_member(info: zipfile.ZipInfo) -> _Member | None:
    raw = info.filename
    mode = info.external_attr >> 16
    kind = stat.S_IFMT(mode) if info.create_system == 3 else 0
    if kind == stat.S_IFLNK:
        raise ArchiveError("a symbolic link (only files and directories are unpacked)", raw)
    if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
        raise ArchiveError("a device, FIFO or socket (only files and directories are unpacked)", raw)
    if info.flag_bits & 0x1:
        raise ArchiveError("an encrypted member", raw)
    parts = member_parts(raw)
    is_dir = info.is_dir() or kind == stat.S_IFDIR
    return None if parts is None else _Member(raw, parts, is_dir, 0 if is_dir else info.file_size)


def _tar_member(info: tarfile.TarInfo) -> _Member | None:
    raw = info.name
    if info.issym():
        raise ArchiveError(f"a symbolic link to {info.linkname!r} (only files and directories are unpacked)", raw)
    if info.islnk():
        raise ArchiveError(f"a hard link to {info.linkname!r} (only files and directories are unpacked)", raw)
    if info.ischr() or info.isblk() or info.isfifo():
        raise ArchiveError("a device or FIFO (only files and directories are unpacked)", raw)
    if info.issparse():
        raise ArchiveError("a sparse file (only plain files and directories are unpacked)", raw)
    if not (info.isreg() or info.isdir()):
        raise ArchiveError(f"an unsupported member type {info.type!r} (only files and directories are unpacked)", raw)
    parts = member_parts(raw)
    return None if parts is None else _Member(raw, parts, info.isdir(), 0 if info.isdir() else info.size)


class _Checker:
    """The archive's declared names, count and sizes, member by member, before anything is written."""

    def __init__(self, limits: UnpackLimits, budget: _Budget) -> None:
        self.limits = limits
        self.budget = budget
        self.count = 0
        self.declared = 0
        self.files: set[tuple[str, ...]] = set()
        self.dirs: set[tuple[str, ...]] = set()

    def add(self, member: _Member | None) -> _Member | None:
        self.count += 1
        if self.count > self.limits.members:
            raise ArchiveError(f"more than {self.limits.members} members; this server unpacks at most that many "
                               "(AFFNAS_MAX_UPLOAD_MEMBERS)")
        if member is None:
            return None
        parents = {member.parts[:i] for i in range(1, len(member.parts))}
        if member.parts in self.files or (not member.is_dir and member.parts in self.dirs) or parents & self.files:
            raise ArchiveError("a duplicate name (another member already takes this path)", member.raw)
        (self.dirs if member.is_dir else self.files).add(member.parts)
        self.dirs |= parents
        if member.size > self.limits.member_bytes:
            raise ArchiveError(f"declares {member.size} bytes; a member may unpack to at most "
                               f"{self.limits.member_bytes} (AFFNAS_MAX_MEMBER_BYTES)", member.raw)
        self.declared += member.size
        self.budget.check_total(self.declared, member.raw, "declares")
        return member


class _Budget:
    def __init__(self, limits: UnpackLimits, archive_bytes: int) -> None:
        self.limits = limits
        self.max_total = min(limits.unpacked_bytes, max(int(limits.ratio * archive_bytes), RATIO_FLOOR_BYTES))
        self.ratio_bound = self.max_total < limits.unpacked_bytes
        self.archive_bytes = archive_bytes
        self.written = 0

    def check_total(self, total: int, member: str, verb: str) -> None:
        if total <= self.max_total:
            return
        if self.ratio_bound:
            raise ArchiveError(
                f"the archive {verb} more than {self.max_total} bytes unpacked at this member: over "
                f"{self.limits.ratio:g} times its own {self.archive_bytes} bytes (AFFNAS_MAX_UNPACK_RATIO)", member)
        raise ArchiveError(f"the archive {verb} more than {self.max_total} bytes unpacked at this member "
                           "(AFFNAS_MAX_UNPACKED_BYTES)", member)


def _write(dest: Path, member: _Member, open_member: Callable[[], IO[bytes] | None], budget: _Budget) -> None:
    path = dest.joinpath(*member.parts)
    if os.path.commonpath([dest, path]) != str(dest):  # cannot happen after member_parts; kept as a backstop
        raise ArchiveError("the name escapes the archive's top", member.raw)
    if member.is_dir:
        path.mkdir(mode=0o755, parents=True, exist_ok=True)
        return
    path.parent.mkdir(mode=0o755, parents=True, exist_ok=True)
    source = open_member()
    if source is None:
        raise ArchiveError("has no data", member.raw)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    with os.fdopen(fd, "wb") as out, source:
        written = 0
        for chunk in _chunks(source):
            written += len(chunk)
            if written > budget.limits.member_bytes:
                raise ArchiveError(f"unpacks to more than {budget.limits.member_bytes} bytes "
                                   "(AFFNAS_MAX_MEMBER_BYTES)", member.raw)
            budget.check_total(budget.written + written, member.raw, "unpacks to")
            out.write(chunk)
    budget.written += written


def _chunks(source: IO[bytes]) -> Iterator[bytes]:
    while chunk := source.read(CHUNK_BYTES):
        yield chunk
