"""The tar a dataset travels in: deterministic, exactly the fingerprinted files, and read back only safely."""

from __future__ import annotations

import io
import os
import shutil
import tarfile
from pathlib import Path

import pytest

from core.datasets.archives import ArchiveError
from core.datasets.catalog import DatasetSpec
from core.datasets.snapshot import dataset_files, dataset_snapshot
from core.datasets.transfer import DatasetChanged, extract_tar, tar_chunks, tar_length
from tests.worker.fixtures import write_folder


def _folder(root: Path) -> DatasetSpec:
    return DatasetSpec("pairs", "folder", root)


def _tar(spec: DatasetSpec, chunk_bytes: int = 1 << 20) -> bytes:
    return b"".join(tar_chunks(dataset_files(spec), chunk_bytes))


def _crafted(*members: tuple[tarfile.TarInfo, bytes | None]) -> io.BytesIO:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as archive:
        for info, data in members:
            if data is not None:
                info.size = len(data)
            archive.addfile(info, io.BytesIO(data) if data is not None else None)
    buffer.seek(0)
    return buffer


def _member(name: str, kind: bytes = tarfile.REGTYPE, link: str = "") -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.type = kind
    info.linkname = link
    return info


def test_the_tar_holds_exactly_the_fingerprinted_files_and_its_length_is_known(tmp_path):
    spec = _folder(write_folder(tmp_path / "pairs"))
    (tmp_path / "pairs" / "README").write_text("not read by training")
    files = dataset_files(spec)
    data = _tar(spec, chunk_bytes=100)  # many chunks per file
    assert len(data) == tar_length(files) and len(data) % tarfile.RECORDSIZE == 0
    with tarfile.open(fileobj=io.BytesIO(data)) as archive:
        members = archive.getmembers()
        assert [m.name for m in members] == [f.rel for f in files]
        assert all(m.isreg() and m.mtime == 0 and m.mode == 0o644 and m.uid == 0 for m in members)
        for member, file in zip(members, files, strict=True):
            extracted = archive.extractfile(member)
            assert extracted is not None and extracted.read() == file.path.read_bytes()


def test_the_same_files_make_the_same_bytes_wherever_they_are(tmp_path):
    here = write_folder(tmp_path / "here")
    there = shutil.copytree(here, tmp_path / "elsewhere" / "there")  # other mtimes, other root
    os.utime(there / "images" / "img0.png", (1, 1))
    assert _tar(_folder(here)) == _tar(_folder(there))


def test_unpacked_files_reproduce_the_fingerprint(tmp_path):
    spec = _folder(write_folder(tmp_path / "pairs"))
    dest = tmp_path / "dest"
    dest.mkdir()
    files, size = extract_tar(io.BytesIO(_tar(spec)), dest, max_bytes=10**9)
    assert (files, size) == (len(dataset_files(spec)), sum(f.size for f in dataset_files(spec)))
    assert dataset_snapshot(_folder(dest)) == dataset_snapshot(spec)


def test_a_file_that_changes_size_while_streamed_stops_the_stream(tmp_path):
    spec = _folder(write_folder(tmp_path / "pairs"))
    files = dataset_files(spec)
    files[0].path.write_bytes(files[0].path.read_bytes() + b"more")
    with pytest.raises(DatasetChanged, match=f"{files[0].rel}: longer than"):
        b"".join(tar_chunks(files))


@pytest.mark.parametrize(("member", "reason"), [
    ((_member("/etc/evil"), b"x"), "an absolute path"),
    ((_member("images/../../evil"), b"x"), "'..'"),
    ((_member("images/link", tarfile.SYMTYPE, "/etc/passwd"), None), "a link to '/etc/passwd'"),
    ((_member("images/hard", tarfile.LNKTYPE, "images/img0.png"), None), "a link to 'images/img0.png'"),
    ((_member("dev", tarfile.CHRTYPE), None), "a member of type"),
])
def test_unsafe_members_are_refused_and_nothing_lands_outside(tmp_path, member, reason):
    dest = tmp_path / "a" / "dest"
    dest.mkdir(parents=True)
    with pytest.raises(ArchiveError, match=reason):
        extract_tar(_crafted((_member("images/ok.png"), b"fine"), member), dest, max_bytes=1000)
    assert not (tmp_path / "a" / "evil").exists() and not (tmp_path / "evil").exists()
    assert sorted(p.name for p in dest.rglob("*")) == ["images", "ok.png"]


def test_more_bytes_than_declared_or_a_name_twice_is_refused(tmp_path):
    dest = tmp_path / "dest"
    dest.mkdir()
    with pytest.raises(ArchiveError, match="more than the 5 bytes the API declared"):
        extract_tar(_crafted((_member("a"), b"abc"), (_member("b"), b"def")), dest, max_bytes=5)
    shutil.rmtree(dest)
    dest.mkdir()
    with pytest.raises(ArchiveError, match="a duplicate name"):
        extract_tar(_crafted((_member("a"), b"abc"), (_member("a"), b"def")), dest, max_bytes=100)


def test_a_truncated_stream_is_an_error(tmp_path):
    spec = _folder(write_folder(tmp_path / "pairs"))
    dest = tmp_path / "dest"
    dest.mkdir()
    with pytest.raises((tarfile.TarError, EOFError)):
        extract_tar(io.BytesIO(_tar(spec)[:2000]), dest, max_bytes=10**9)
