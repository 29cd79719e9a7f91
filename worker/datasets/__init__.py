"""Datasets as the paper's three-class problem, preprocessed once and cached.

:func:`load_splits` is the one entry point: it resolves a catalog spec to its reader
(``synthetic``, ``umd``, ``iit_aff``, ``folder``), decodes and crops every object once
per dataset into the shared on-disk cache (the source pool), resizes that once per
input size, and returns train / validation / test splits: rows of the memory-mapped pool,
not copies. Class ids: 0 background, 1 grasp, 2 dont_grasp.
"""

from __future__ import annotations

from pathlib import Path

from core.datasets.catalog import DatasetSpec
from search_space.resolve import mask_size_for
from worker.datasets import folder, iit, synthetic, umd
from worker.datasets.base import DatasetError, Item, SplitArrays, Splits, UnreadableFileError
from worker.datasets.cache import load_or_build, sized_pool_key, source_pool_key
from worker.datasets.pool import Pool, build_source_pool, resize_pool
from worker.datasets.splits import DEFAULT_TEST_FRACTION, check_fraction, train_val_indices

__all__ = ["DatasetError", "SplitArrays", "Splits", "UnreadableFileError", "list_items", "load_splits"]


def list_items(spec: DatasetSpec) -> list[Item]:
    """The source images of a dataset, without decoding them."""
    if spec.kind == "synthetic":
        return synthetic.list_items(spec.options)
    if spec.kind == "umd":
        return umd.list_items(spec.path)
    if spec.kind == "iit_aff":
        return iit.list_items(spec.path)
    if spec.kind == "folder":
        return folder.list_items(spec.path)
    raise DatasetError(f"dataset {spec.name}: unknown kind {spec.kind!r} (expected synthetic, umd, iit_aff or folder)")


def load_splits(
    spec: DatasetSpec, input_size: int, *, cache_dir: Path, seed: int = 0, val_fraction: float = 0.15
) -> Splits:
    """Train / validation / test crops of ``spec`` at ``input_size`` (masks at ``ceil(input_size / 2)``).

    The first call on a host decodes the dataset into ``cache_dir`` (under a lock; other
    callers wait, then share it), and the first call at each input size resizes that
    decoded source; later calls memory-map the cached arrays. The test split
    is fixed by the dataset (options ``test_fraction``, ``test_seed``); validation is held out
    of training by ``seed`` and ``val_fraction``. Raises :class:`DatasetError` naming the file
    or directory on a missing path, a wrong layout, labels outside the known ids, too many
    unreadable files, or an empty split.
    """
    val_fraction = check_fraction("val_fraction", val_fraction)
    test_fraction = check_fraction(
        f"dataset {spec.name} option test_fraction", spec.options.get("test_fraction", DEFAULT_TEST_FRACTION)
    )
    test_seed = spec.options.get("test_seed", 0)
    if isinstance(test_seed, bool) or not isinstance(test_seed, int):
        raise DatasetError(f"dataset {spec.name} option test_seed: expected an integer (got {test_seed!r})")
    where = f"dataset {spec.name} ({spec.kind}{', ' + str(spec.path) if spec.path else ''})"
    decoded = False

    def build_source() -> Pool:
        return build_source_pool(list_items(spec), test_fraction, test_seed, where, spill_dir=cache_dir)

    def build() -> Pool:
        nonlocal decoded
        source, decoded = load_or_build(cache_dir, source_pool_key(spec), build_source)
        return resize_pool(source, input_size, spill_dir=cache_dir)

    key = sized_pool_key(spec, input_size)
    pool, _ = load_or_build(cache_dir, key, build, decodes=False)
    n_test = pool.n_test
    train_idx, val_idx = train_val_indices(pool.groups[n_test:], pool.group_names, seed, val_fraction, where)
    train_idx += n_test
    val_idx += n_test
    return Splits(
        train=SplitArrays(pool.images, pool.masks, train_idx),  # rows of the mapped pool, not copies
        val=SplitArrays(pool.images, pool.masks, val_idx),
        test=SplitArrays(pool.images[:n_test], pool.masks[:n_test]),
        skipped=pool.skipped,
        source=f"{where}; cache {cache_dir / key}",
        input_size=input_size,
        mask_size=mask_size_for(input_size),
        empty_masks=pool.empty_masks,
        skipped_examples=pool.skipped_examples,
        decoded=decoded,
    )
