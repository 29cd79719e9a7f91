"""A dataset's snapshot fingerprint: the same data anywhere, any change noticed, the content hashed once per stamp."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from core.datasets import snapshot as snap
from core.datasets.catalog import BUILTIN, SYNTHETIC_GENERATOR_VERSION, DatasetSpec
from core.datasets.layouts import DatasetError
from core.datasets.snapshot import SnapshotMismatch, check_snapshot, dataset_files, dataset_snapshot
from tests.worker.fixtures import write_folder, write_iit, write_umd


def folder(root: Path, name: str = "pairs") -> DatasetSpec:
    return DatasetSpec(name, "folder", root)


def shift_mtimes(root: Path, by_ns: int) -> None:
    for path in root.rglob("*"):
        st = path.stat()
        os.utime(path, ns=(st.st_atime_ns + by_ns, st.st_mtime_ns + by_ns))


def test_the_same_files_elsewhere_with_other_mtimes_have_the_same_snapshot(tmp_path):
    here = write_folder(tmp_path / "machine-a" / "data")
    there = tmp_path / "machine-b" / "elsewhere" / "copy"
    shutil.copytree(here, there)  # copytree keeps mtimes: move them so they differ
    shift_mtimes(there, 3_600 * 10**9)
    assert dataset_files(folder(here))[0].mtime_ns != dataset_files(folder(there))[0].mtime_ns
    assert dataset_snapshot(folder(here)) == dataset_snapshot(folder(there, "another-name"))
    assert dataset_snapshot(folder(here), tmp_path / "cache-a") == dataset_snapshot(folder(there), tmp_path / "cache-b")
    assert len(dataset_snapshot(folder(here))) == 64


@pytest.mark.parametrize("write", [write_umd, write_iit])
def test_every_layout_is_fingerprinted_by_the_files_it_reads(tmp_path, write):
    kind = "umd" if write is write_umd else "iit_aff"
    root = write(tmp_path / "d")
    spec = DatasetSpec("d", kind, root)
    files = [f.rel for f in dataset_files(spec)]
    assert files == sorted(files) and all(not Path(rel).is_absolute() for rel in files)
    assert any(rel.endswith((".mat", ".txt")) for rel in files)  # the labels count, not just the images
    before = dataset_snapshot(spec)
    (root / "README.txt").write_text("not read by training")
    if kind == "umd":
        next((root / "tools").iterdir()).joinpath("knife_01_00000001_depth.png").write_bytes(b"depth, not read")
    assert dataset_snapshot(spec) == before


def test_a_content_change_of_the_same_size_changes_it(tmp_path):
    root = write_folder(tmp_path / "d")
    before = dataset_snapshot(folder(root))
    mask = root / "masks" / "img3.png"
    data = bytearray(mask.read_bytes())
    data[-20] ^= 0xFF
    mask.write_bytes(bytes(data))
    assert mask.stat().st_size == len(data)
    assert dataset_snapshot(folder(root)) != before


def test_a_file_added_removed_or_renamed_changes_it(tmp_path):
    root = write_folder(tmp_path / "d", n=4)
    seen = {dataset_snapshot(folder(root))}
    shutil.copy(root / "images" / "img0.png", root / "images" / "img9.png")  # added (its mask is missing)
    seen.add(dataset_snapshot(folder(root)))
    shutil.copy(root / "masks" / "img0.png", root / "masks" / "img9.png")  # its mask added
    seen.add(dataset_snapshot(folder(root)))
    (root / "images" / "img9.png").unlink()  # removed
    (root / "masks" / "img9.png").unlink()
    assert dataset_snapshot(folder(root)) in seen  # back to the first
    (root / "images" / "img1.png").rename(root / "images" / "img7.png")  # renamed (with its mask)
    (root / "masks" / "img1.png").rename(root / "masks" / "img7.png")
    seen.add(dataset_snapshot(folder(root)))
    assert len(seen) == 4


def test_the_content_is_hashed_again_only_when_the_stamp_changes(tmp_path, monkeypatch):
    root = write_folder(tmp_path / "d")
    cache = tmp_path / "cache"
    monkeypatch.setattr(snap, "_memo", {})
    hashed = snap.hashes_in_process
    first = dataset_snapshot(folder(root), cache)
    assert snap.hashes_in_process == hashed + 1
    assert dataset_snapshot(folder(root), cache) == first  # the process's memo
    monkeypatch.setattr(snap, "_memo", {})  # another process on the same machine: the cache file
    assert dataset_snapshot(folder(root), cache) == first
    assert snap.hashes_in_process == hashed + 1
    cached = json.loads((cache / "snapshots" / "pairs.json").read_text())
    assert cached["snapshot"] == first and cached["files"] == 12

    (root / "images" / "img0.png").touch()  # the stamp changes, the content does not
    os.utime(root / "images" / "img0.png", ns=(1, 1))
    assert dataset_snapshot(folder(root), cache) == first
    assert snap.hashes_in_process == hashed + 2
    shutil.copy(root / "images" / "img1.png", root / "images" / "img0.png")
    assert dataset_snapshot(folder(root), cache) != first
    assert snap.hashes_in_process == hashed + 3


def test_a_damaged_cache_file_is_hashed_again(tmp_path, monkeypatch):
    root = write_folder(tmp_path / "d")
    cache = tmp_path / "cache"
    first = dataset_snapshot(folder(root), cache)
    (cache / "snapshots" / "pairs.json").write_text("{not json")
    monkeypatch.setattr(snap, "_memo", {})
    assert dataset_snapshot(folder(root), cache) == first


def test_synthetic_is_its_generator_version_and_options(monkeypatch):
    plain = dataset_snapshot(BUILTIN["synthetic"])
    assert plain == dataset_snapshot(DatasetSpec("synthetic", "synthetic"))
    assert dataset_snapshot(DatasetSpec("synthetic", "synthetic", options={"n_images": 50})) != plain
    monkeypatch.setattr(snap, "SYNTHETIC_GENERATOR_VERSION", SYNTHETIC_GENERATOR_VERSION + 1)
    assert dataset_snapshot(BUILTIN["synthetic"]) != plain


def test_the_worker_generator_version_is_the_cores():
    from worker.datasets import synthetic

    assert synthetic.GENERATOR_VERSION == SYNTHETIC_GENERATOR_VERSION


def test_a_missing_dataset_is_a_dataset_error_naming_it(tmp_path):
    with pytest.raises(DatasetError, match="no such directory"):
        dataset_snapshot(folder(tmp_path / "gone"), tmp_path / "cache")


def test_check_names_the_dataset_both_snapshots_and_what_to_do(tmp_path):
    root = write_folder(tmp_path / "d")
    spec = folder(root)
    recorded = dataset_snapshot(spec)
    check_snapshot(spec, recorded, tmp_path / "cache")
    check_snapshot(spec, None, tmp_path / "cache")  # not recorded: not checked
    (root / "masks" / "img0.png").unlink()
    with pytest.raises(SnapshotMismatch) as raised:
        check_snapshot(spec, recorded, tmp_path / "cache")
    message = str(raised.value)
    local = dataset_snapshot(spec)
    assert f"the worker's copy of dataset pairs ({root}, snapshot {local})" in message
    assert f"does not match the snapshot the search recorded ({recorded}); sync the files" in message
    with pytest.raises(SnapshotMismatch, match=r"synthetic dataset synthetic .*same affnas version"):
        check_snapshot(BUILTIN["synthetic"], "0" * 64, None)
