import multiprocessing
from pathlib import Path

import numpy as np

from core.datasets.catalog import DatasetSpec
from tests.worker.fixtures import write_umd
from worker.datasets import cache, load_splits


def test_second_load_reuses_the_cache_without_decoding(tmp_path):
    root = write_umd(tmp_path / "umd")
    spec = DatasetSpec("umd-mini", "umd", root)
    before = cache.builds_in_process
    first = load_splits(spec, 32, cache_dir=tmp_path / "cache")
    assert first.decoded and cache.builds_in_process == before + 1
    (directory,) = [p for p in (tmp_path / "cache").iterdir() if p.is_dir() and p.name.endswith("-s32")]
    mtimes = {p.name: p.stat().st_mtime_ns for p in directory.iterdir()}
    second = load_splits(spec, 32, cache_dir=tmp_path / "cache", seed=3)
    assert not second.decoded and cache.builds_in_process == before + 1
    assert {p.name: p.stat().st_mtime_ns for p in directory.iterdir()} == mtimes
    assert isinstance(second.test.images, np.memmap)
    assert np.array_equal(first.test.masks, second.test.masks)


def test_cache_is_per_input_size_and_spec_and_decodes_once_per_spec(tmp_path):
    root = write_umd(tmp_path / "umd")
    before = cache.builds_in_process
    s32 = load_splits(DatasetSpec("umd-mini", "umd", root), 32, cache_dir=tmp_path / "cache")
    s40 = load_splits(DatasetSpec("umd-mini", "umd", root), 40, cache_dir=tmp_path / "cache")
    other = load_splits(DatasetSpec("umd-mini", "umd", root, {"test_fraction": 0.3}), 32, cache_dir=tmp_path / "cache")
    assert (s32.decoded, s40.decoded, other.decoded) == (True, False, True)
    assert cache.builds_in_process == before + 2
    assert s40.train.images.shape[1:] == (40, 40, 3) and s40.train.masks.shape[1:] == (20, 20)
    assert len(s40.train) == len(s32.train) and len(s40.test) == len(s32.test)
    dirs = sorted(p.name for p in (tmp_path / "cache").iterdir() if p.is_dir())
    assert len([d for d in dirs if d.endswith("-source")]) == 2 and len([d for d in dirs if "-s" in d[-4:]]) == 3
    assert not [p for p in (tmp_path / "cache").iterdir() if ".tmp-" in p.name]


def test_adding_files_invalidates_the_cache(tmp_path):
    root = write_umd(tmp_path / "umd")
    spec = DatasetSpec("umd-mini", "umd", root)
    load_splits(spec, 32, cache_dir=tmp_path / "cache")
    write_umd(root, instances=("spoon_02",))
    again = load_splits(spec, 32, cache_dir=tmp_path / "cache")
    assert again.decoded and len(again.train) + len(again.val) + len(again.test) == 15


def _load_in_child(root: str, cache_dir: str) -> tuple[bool, int]:
    splits = load_splits(DatasetSpec("umd-mini", "umd", Path(root)), 32, cache_dir=Path(cache_dir))
    return splits.decoded, len(splits.train)


def test_two_processes_share_one_build(tmp_path):
    root = write_umd(tmp_path / "umd", instances=tuple(f"knife_{i:02d}" for i in range(1, 30)), views=4)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        results = pool.starmap(_load_in_child, [(str(root), str(tmp_path / "cache"))] * 2)
    assert sorted(decoded for decoded, _ in results) == [False, True]
    assert results[0][1] == results[1][1]
    assert len([p for p in (tmp_path / "cache").iterdir() if p.is_dir()]) == 2  # the source and one size


def test_training_and_validation_splits_are_rows_of_the_mapped_pool_not_copies(tmp_path):
    splits = load_splits(DatasetSpec("umd-mini", "umd", write_umd(tmp_path / "umd")), 32, cache_dir=tmp_path / "cache")
    for split in (splits.train, splits.val):
        assert isinstance(split.source_images, np.memmap) and isinstance(split.source_masks, np.memmap)
        assert split.rows is not None and len(split) == len(split.rows) < len(split.source_images)
        assert np.array_equal(split.images, np.asarray(split.source_images)[split.rows])
    n_test = len(splits.test)
    rows = np.sort(np.concatenate([splits.train.row_index(), splits.val.row_index()]))
    assert np.array_equal(rows, np.arange(n_test, n_test + len(splits.train) + len(splits.val)))
