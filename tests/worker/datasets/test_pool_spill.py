"""Building a pool for the cache spills its crops to a temporary file: the same arrays as in memory, in the pool's
order (test first), and the build's memory does not hold the dataset's crops."""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from core.datasets.catalog import DatasetSpec
from tests.worker.fixtures import write_umd
from worker.datasets import load_splits
from worker.datasets.base import Item, RawObject, UnreadableFileError
from worker.datasets.pool import SOURCE_SIZE, build_source_pool, resize_pool

SIDE = 48


def _load(i: int) -> list[RawObject]:
    if i == 7:
        raise UnreadableFileError("frame 7: cannot decode")
    rng = np.random.default_rng(i)
    mask = np.zeros((SIDE, SIDE), dtype=np.uint8)
    mask[4 + i % 5 : 40, 6 : 30 + i % 9] = 1 + i % 2
    return [RawObject(image=rng.integers(0, 256, (SIDE, SIDE, 3), dtype=np.uint8), mask=mask)]


def _items(n: int) -> list[Item]:
    return [Item(key=f"frame {i}", group=f"inst_{i % 12:02d}", load=partial(_load, i)) for i in range(n)]


def test_a_spilled_pool_equals_the_pool_built_in_memory_and_leaves_no_file(tmp_path: Path):
    items = _items(60)
    in_memory = build_source_pool(items, 0.2, 0, "test data")
    spilled = build_source_pool(items, 0.2, 0, "test data", spill_dir=tmp_path)
    assert isinstance(spilled.images, np.memmap) and isinstance(spilled.masks, np.memmap)
    assert np.array_equal(in_memory.images, spilled.images) and np.array_equal(in_memory.masks, spilled.masks)
    assert np.array_equal(in_memory.groups, spilled.groups) and in_memory.group_names == spilled.group_names
    assert (in_memory.n_test, in_memory.skipped) == (spilled.n_test, spilled.skipped) and spilled.skipped == 1
    test_groups = {spilled.group_names[g] for g in spilled.groups[: spilled.n_test]}
    assert not test_groups & {spilled.group_names[g] for g in spilled.groups[spilled.n_test :]}  # test crops first
    for size in (32, 46):
        a, b = resize_pool(in_memory, size), resize_pool(spilled, size, spill_dir=tmp_path)
        assert isinstance(b.images, np.memmap)
        assert np.array_equal(a.images, b.images) and np.array_equal(a.masks, b.masks)
    assert list(tmp_path.iterdir()) == []  # the temporary files are unlinked


def _peak_bytes(build: Callable[[], object]) -> int:
    """The peak of traced allocations (numpy's included) while ``build`` runs."""
    tracemalloc.start()
    try:
        build()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_building_with_a_spill_directory_does_not_hold_the_crops_in_memory(tmp_path: Path):
    items = _items(300)
    crops_bytes = 300 * (SOURCE_SIZE * SOURCE_SIZE * 4)  # image and mask of every source crop: 19.7 MB
    in_memory = _peak_bytes(lambda: build_source_pool(items, 0.2, 0, "test data"))
    spilled = _peak_bytes(lambda: build_source_pool(items, 0.2, 0, "test data", spill_dir=tmp_path))
    assert in_memory > crops_bytes  # the list of crops, then their stacked copy
    assert spilled < crops_bytes / 8


def test_the_worker_preprocesses_a_dataset_through_the_spill(tmp_path: Path):
    root = write_umd(tmp_path / "umd", instances=tuple(f"knife_{i:02d}" for i in range(1, 9)), views=20)
    crops_bytes = 160 * (SOURCE_SIZE * SOURCE_SIZE * 4)
    peak = _peak_bytes(lambda: load_splits(DatasetSpec("umd-mini", "umd", root), 32, cache_dir=tmp_path / "cache"))
    assert peak < crops_bytes / 4
    splits = load_splits(DatasetSpec("umd-mini", "umd", root), 32, cache_dir=tmp_path / "cache")
    assert len(splits.train) + len(splits.val) + len(splits.test) == 160 and not splits.decoded
    assert not [p for p in (tmp_path / "cache").iterdir() if p.name.startswith(".")]
