"""TensorData: a split read per batch from the memory-mapped cache gives the very tensors of the split held in
memory, with memory that does not grow with the file; `evaluate` gives the same results on either path."""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import torch

from core.datasets.catalog import DatasetSpec
from core.recipe import Recipe
from search_space.genome import Genome
from tests.worker.fixtures import TINY_GENOME
from worker import tensor_data, training
from worker.datasets import SplitArrays
from worker.tensor_data import TensorData, dense_bytes, normalize_images, tensor_splits

SMALL = DatasetSpec("syn-small", "synthetic", options={"n_images": 120})


def mapped_pool(directory: Path, n: int, side: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random images and masks saved as .npy and mapped back as the cache maps them (``mmap_mode="r"``)."""
    rng = np.random.default_rng(seed)
    m = -(-side // 2)
    np.save(directory / "images.npy", rng.integers(0, 256, (n, side, side, 3), dtype=np.uint8))
    np.save(directory / "masks.npy", rng.integers(0, 3, (n, m, m), dtype=np.uint8))
    return np.load(directory / "images.npy", mmap_mode="r"), np.load(directory / "masks.npy", mmap_mode="r")


def assert_same_batches(a: TensorData, b: TensorData, batches: list[torch.Tensor]) -> None:
    for index in batches:
        (xa, ya), (xb, yb) = a.batch(index), b.batch(index)
        assert xa.dtype == xb.dtype == torch.float32 and ya.dtype == yb.dtype == torch.int64
        assert xb.is_contiguous(memory_format=torch.channels_last)
        assert torch.equal(xa, xb) and torch.equal(ya, yb)


def test_per_batch_reads_give_the_dense_splits_tensors_bit_for_bit(tmp_path):
    images, masks = mapped_pool(tmp_path, 300, 12)
    rows = np.random.default_rng(1).permutation(300)[:217]
    dense = TensorData(SplitArrays(images, masks, rows), dense_max_bytes=1 << 30)
    read = TensorData(SplitArrays(images, masks, rows), dense_max_bytes=0)
    in_memory = TensorData(SplitArrays(np.array(images)[rows], np.array(masks)[rows]), dense_max_bytes=0)
    assert dense.dense and not read.dense and not in_memory.dense
    assert read._image_reader.reads_file and not in_memory._image_reader.reads_file
    order = torch.randperm(217, generator=torch.Generator().manual_seed(0))
    batches = [order[i : i + 64] for i in range(0, 217, 64)] + [torch.arange(0, 217), torch.arange(200, 217)]
    assert_same_batches(dense, read, batches)
    assert_same_batches(dense, in_memory, batches)
    assert np.array_equal(read.targets(), np.asarray(masks)[rows]) and np.array_equal(dense.targets(), read.targets())
    assert read.pixels == dense.pixels == 217 * 6 * 6


def test_a_slice_of_a_mapping_is_read_at_its_own_offset(tmp_path):
    images, masks = mapped_pool(tmp_path, 100, 8)
    read = TensorData(SplitArrays(images[37:90], masks[37:90]), dense_max_bytes=0)  # as the test split is
    assert read._image_reader.reads_file and len(read) == 53
    x, y = read.batch(torch.tensor([0, 52, 5, 6, 7]))
    picked = [37, 89, 42, 43, 44]
    assert torch.equal(x.permute(0, 2, 3, 1), normalize_images(torch.from_numpy(np.array(images[picked]))))
    assert torch.equal(y, torch.from_numpy(np.array(masks[picked])).to(torch.int64))


def test_an_index_outside_the_split_is_refused(tmp_path):
    images, masks = mapped_pool(tmp_path, 20, 8)
    read = TensorData(SplitArrays(images, masks, np.arange(5, 15)), dense_max_bytes=0)
    with pytest.raises(IndexError):
        read.batch(torch.tensor([10]))


def test_splits_built_together_share_the_dense_budget(tmp_path):
    images, masks = mapped_pool(tmp_path, 100, 8)
    a, b = SplitArrays(images, masks, np.arange(60)), SplitArrays(images, masks, np.arange(60, 100))
    first, second = tensor_splits(a, b, dense_max_bytes=dense_bytes(a) + dense_bytes(b) - 1)
    assert first.dense and not second.dense
    assert first.held_bytes == dense_bytes(a) and second.held_bytes == 0
    assert all(d.dense for d in tensor_splits(a, b, dense_max_bytes=dense_bytes(a) + dense_bytes(b)))


def _status_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise AssertionError(f"{field} not in /proc/self/status")


def test_a_pool_far_larger_than_the_budget_trains_without_its_pages_in_memory(tmp_path):
    side, n = 64, 24_000  # 12 KiB a row: 295 MB of images
    images = np.lib.format.open_memmap(tmp_path / "images.npy", mode="w+", dtype=np.uint8, shape=(n, side, side, 3))
    rng = np.random.default_rng(0)
    for start in range(0, n, 2000):
        images[start : start + 2000] = rng.integers(0, 256, (min(2000, n - start), side, side, 3), dtype=np.uint8)
    images.flush()
    del images
    np.save(tmp_path / "masks.npy", np.zeros((n, side // 2, side // 2), np.uint8))
    pool = np.load(tmp_path / "images.npy", mmap_mode="r"), np.load(tmp_path / "masks.npy", mmap_mode="r")
    file_kib = pool[0].nbytes // 1024
    rows = np.arange(0, n, dtype=np.int64)
    split = SplitArrays(pool[0], pool[1], rows)
    assert dense_bytes(split) > 4 * tensor_data.DENSE_MAX_BYTES

    anon0, file0 = _status_kib("RssAnon"), _status_kib("RssFile")
    data = TensorData(split)  # the default budget: too large for it, read per batch
    order = torch.randperm(n, generator=torch.Generator().manual_seed(0))
    checksum = 0.0
    for start in range(0, n, 64):  # one epoch of random batches
        x, y = data.batch(order[start : start + 64])
        checksum += float(x[0, 0, 0, 0]) + int(y[0, 0, 0])
    anon_kib, file_kib_grown = _status_kib("RssAnon") - anon0, _status_kib("RssFile") - file0
    assert not data.dense and data._image_reader.reads_file
    assert anon_kib < file_kib // 10, f"RssAnon grew by {anon_kib} KiB over a {file_kib} KiB pool"
    assert file_kib_grown < file_kib // 10, f"RssFile grew by {file_kib_grown} KiB over a {file_kib} KiB pool"

    file1 = _status_kib("RssFile")  # the control: indexing the mapping itself does count its pages
    for start in range(0, n, 64):
        checksum += float(np.take(pool[0], order[start : start + 64].numpy(), axis=0)[0, 0, 0, 0])
    assert _status_kib("RssFile") - file1 > file_kib // 2
    assert checksum == checksum


@pytest.fixture
def no_prepared(monkeypatch):
    monkeypatch.setattr(training, "_prepared", OrderedDict())


def test_evaluate_is_the_same_on_dense_and_per_batch_splits(tmp_path, monkeypatch, no_prepared):
    recipe = Recipe(epochs=2, batch_size=16, seed=3)
    genome = Genome.from_dict(TINY_GENOME)
    dense = training.evaluate(genome, SMALL, recipe, cache_dir=tmp_path)
    assert all(d.dense for d in next(iter(training._prepared.values()))[1:])
    monkeypatch.setattr(training, "_prepared", OrderedDict())
    monkeypatch.setattr(tensor_data, "DENSE_MAX_BYTES", 0)
    read = training.evaluate(genome, SMALL, recipe, cache_dir=tmp_path)
    assert not any(d.dense for d in next(iter(training._prepared.values()))[1:])
    assert read.history == dense.history and read.val_accuracy == dense.val_accuracy
    assert read.val_loss == dense.val_loss and read.val_miou == dense.val_miou and read.n_train == dense.n_train
