"""Archives written by the tests: a dataset tree as ``.zip`` or ``.tar.gz``, and hostile archives member by member."""

from __future__ import annotations

import io
import stat
import struct
import tarfile
import zipfile
from dataclasses import dataclass
from pathlib import Path


def zip_tree(root: Path, out: Path, prefix: str = "") -> Path:
    """Every file under ``root`` into the zip ``out``, named relative to ``root`` (under ``prefix``)."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(root.rglob("*")):
            if path.is_file():
                zf.write(path, prefix + path.relative_to(root).as_posix())
    return out


def targz_tree(root: Path, out: Path, prefix: str = "") -> Path:
    """``root``'s tree (directories too) into the tar.gz ``out``, as ``tar czf out -C root .`` would."""
    with tarfile.open(out, "w:gz") as tf:
        tf.add(root, arcname=prefix.rstrip("/") or ".")
    return out


def tree_archive(root: Path, out: Path, prefix: str = "") -> Path:
    """``zip_tree`` or ``targz_tree``, by the suffix of ``out``."""
    return (zip_tree if out.suffix == ".zip" else targz_tree)(root, out, prefix)


@dataclass(frozen=True)
class Entry:
    """One member of a hand-made archive: a file (``data``), a directory, or a link (``link`` target)."""

    name: str
    data: bytes = b""
    kind: str = "file"  # file, dir, symlink, hardlink, device
    link: str = ""


def hostile_zip(out: Path, entries: list[Entry]) -> Path:
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for entry in entries:
            info = zipfile.ZipInfo(entry.name)
            info.create_system = 3
            mode = {"file": stat.S_IFREG | 0o644, "dir": stat.S_IFDIR | 0o755, "symlink": stat.S_IFLNK | 0o777,
                    "device": stat.S_IFCHR | 0o644}[entry.kind]
            info.external_attr = mode << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, entry.link.encode() if entry.kind == "symlink" else entry.data)
    return out


def hostile_targz(out: Path, entries: list[Entry]) -> Path:
    types = {"file": tarfile.REGTYPE, "dir": tarfile.DIRTYPE, "symlink": tarfile.SYMTYPE,
             "hardlink": tarfile.LNKTYPE, "device": tarfile.CHRTYPE}
    with tarfile.open(out, "w:gz") as tf:
        for entry in entries:
            info = tarfile.TarInfo(entry.name)
            info.type = types[entry.kind]
            info.linkname = entry.link
            info.size = len(entry.data) if entry.kind == "file" else 0
            tf.addfile(info, io.BytesIO(entry.data) if entry.kind == "file" else None)
    return out


def hostile_archive(out: Path, entries: list[Entry]) -> Path:
    return (hostile_zip if out.suffix == ".zip" else hostile_targz)(out, entries)


def lying_zip(out: Path, name: str, real_bytes: int, declared_bytes: int) -> Path:
    """A zip whose one member (zeros) unpacks to ``real_bytes`` while both its headers say ``declared_bytes``."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(name, bytes(real_bytes))
    data = bytearray(out.read_bytes())
    local = data.index(b"PK\x03\x04")
    struct.pack_into("<I", data, local + 22, declared_bytes)
    central = data.index(b"PK\x01\x02")
    struct.pack_into("<I", data, central + 24, declared_bytes)
    out.write_bytes(bytes(data))
    return out
