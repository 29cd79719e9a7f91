"""Unpacking untrusted archives: every hostile member refused by name, before it lands on disk."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from core.datasets.archives import ArchiveError, UnpackLimits, member_parts, unpack
from tests.support.archives import Entry, hostile_archive, lying_zip, tree_archive

LIMITS = UnpackLimits(unpacked_bytes=10_000_000, members=100, member_bytes=5_000_000, ratio=1000.0)
FORMATS = ["a.zip", "a.tar.gz"]


def files_under(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


@pytest.mark.parametrize("archive_name", FORMATS)
def test_a_tree_unpacks_as_it_was(tmp_path, archive_name):
    src = tmp_path / "src"
    (src / "images").mkdir(parents=True)
    (src / "images" / "a.png").write_bytes(b"png bytes")
    (src / "masks").mkdir()
    (src / "masks" / "a.png").write_bytes(b"mask")
    archive = tree_archive(src, tmp_path / archive_name)
    dest = tmp_path / "dest"
    dest.mkdir()
    assert unpack(archive, dest, LIMITS) == 13
    assert files_under(dest) == ["images", "images/a.png", "masks", "masks/a.png"]
    assert (dest / "images" / "a.png").read_bytes() == b"png bytes"


HOSTILE = [
    ([Entry("../evil.txt", b"x")], "../evil.txt: a '..' component would escape"),
    ([Entry("ok/../../evil.txt", b"x")], "ok/../../evil.txt: a '..' component"),
    ([Entry("/etc/evil.txt", b"x")], "/etc/evil.txt: an absolute path"),
    ([Entry("images\\..\\evil.txt", b"x")], "a backslash in the name"),
    ([Entry("images/link.png", kind="symlink", link="/etc/passwd")], "images/link.png: a symbolic link"),
    ([Entry("masks/dev", kind="device")], "masks/dev: a device"),
    ([Entry("a.png", b"1"), Entry("a.png", b"2")], "a.png: a duplicate name"),
    ([Entry("a", b"1"), Entry("a/b.png", b"2")], "a/b.png: a duplicate name"),
]


@pytest.mark.parametrize("archive_name", FORMATS)
@pytest.mark.parametrize(("entries", "message"), HOSTILE, ids=[m for _, m in HOSTILE])
def test_a_hostile_member_is_refused_by_name_before_anything_is_written(tmp_path, archive_name, entries, message):
    archive = hostile_archive(tmp_path / archive_name, [Entry("first.txt", b"written first?"), *entries])
    dest = tmp_path / "deep" / "dest"
    dest.mkdir(parents=True)
    with pytest.raises(ArchiveError) as refused:
        unpack(archive, dest, LIMITS)
    assert message in str(refused.value)
    assert files_under(dest) == []  # not even the innocent first member
    assert sorted(os.listdir(tmp_path / "deep")) == ["dest"] and not (tmp_path / "evil.txt").exists()


def test_a_hard_link_in_a_tar_is_refused(tmp_path):
    archive = hostile_archive(tmp_path / "a.tar.gz", [Entry("a.png", b"1"), Entry("b.png", kind="hardlink",
                                                                                link="a.png")])
    with pytest.raises(ArchiveError, match=r"b\.png: a hard link to 'a\.png'"):
        unpack(archive, tmp_path, LIMITS)


@pytest.mark.parametrize("archive_name", FORMATS)
def test_a_bomb_over_the_unpacked_limit_is_refused_from_its_headers(tmp_path, archive_name):
    small = UnpackLimits(unpacked_bytes=1_000_000, members=100, member_bytes=5_000_000, ratio=10_000.0)
    archive = hostile_archive(tmp_path / archive_name, [Entry("zeros.bin", bytes(3_000_000))])
    dest = tmp_path / "dest"
    dest.mkdir()
    with pytest.raises(ArchiveError, match=r"zeros\.bin: the archive declares more than 1000000 bytes unpacked .*"
                                           r"AFFNAS_MAX_UNPACKED_BYTES"):
        unpack(archive, dest, small)
    assert files_under(dest) == []


def test_a_zip_bomb_whose_headers_lie_is_stopped_while_unpacking(tmp_path):
    archive = lying_zip(tmp_path / "a.zip", "zeros.bin", real_bytes=3_000_000, declared_bytes=100)
    dest = tmp_path / "dest"
    dest.mkdir()
    with pytest.raises(ArchiveError, match=r"zeros\.bin"):
        unpack(archive, dest, UnpackLimits(unpacked_bytes=1_000_000, members=10, member_bytes=1_000_000, ratio=1e4))
    assert not (dest / "zeros.bin").exists() or (dest / "zeros.bin").stat().st_size <= 1_000_000


@pytest.mark.parametrize("archive_name", FORMATS)
def test_the_compression_ratio_is_bounded(tmp_path, archive_name):
    archive = hostile_archive(tmp_path / archive_name, [Entry("zeros.bin", bytes(20_000_000))])
    limits = UnpackLimits(unpacked_bytes=100_000_000, members=10, member_bytes=100_000_000, ratio=50.0)
    with pytest.raises(ArchiveError, match=r"zeros\.bin: .*over 50 times its own \d+ bytes .*AFFNAS_MAX_UNPACK_RATIO"):
        unpack(archive, tmp_path, limits)


@pytest.mark.parametrize("archive_name", FORMATS)
def test_member_count_and_member_size_are_bounded(tmp_path, archive_name):
    many = hostile_archive(tmp_path / archive_name, [Entry(f"f{i}.txt", b"x") for i in range(11)])
    with pytest.raises(ArchiveError, match=r"more than 10 members.*AFFNAS_MAX_UPLOAD_MEMBERS"):
        unpack(many, tmp_path, UnpackLimits(10**6, 10, 10**6, 1e4))
    (tmp_path / "big").mkdir()
    big = hostile_archive(tmp_path / "big" / archive_name, [Entry("big.bin", bytes(2000))])
    with pytest.raises(ArchiveError, match=r"big\.bin: declares 2000 bytes.*AFFNAS_MAX_MEMBER_BYTES"):
        unpack(big, tmp_path, UnpackLimits(10**6, 10, 1000, 1e4))


def test_not_an_archive(tmp_path):
    junk = tmp_path / "a.zip"
    junk.write_bytes(b"hello, not a zip")
    with pytest.raises(ArchiveError, match=r"neither a \.zip nor a \.tar\.gz"):
        unpack(junk, tmp_path, LIMITS)
    truncated = tmp_path / "t.tar.gz"
    truncated.write_bytes(b"\x1f\x8b\x08\x00garbage")
    with pytest.raises(ArchiveError, match="cannot be read"):
        unpack(truncated, tmp_path, LIMITS)


def test_member_names():
    assert member_parts("./tools/a_01/x.jpg") == ("tools", "a_01", "x.jpg")
    assert member_parts("./") is None
    assert member_parts("__MACOSX/tools/._x.jpg") is None and member_parts("tools/._x.jpg") is None
    for bad in ("C:/x", "a/\x00b", "a/" + "n" * 256):
        with pytest.raises(ArchiveError):
            member_parts(bad)
