"""Decoding a dataset once into its *source pool*, and the pool of each input size from it.

A pool holds the test crops first, then the training crops (validation is held out of
the latter later, per recipe seed). The source pool is every object crop, padded to a
square, at :data:`SOURCE_SIZE` pixels with its mask at the same size: the dataset's
files are decoded once for it. The pool of an input size S is the source pool resized
(images bilinearly to S, masks with nearest neighbour to ``ceil(S / 2)``), without
touching the files again. Built for the cache (``spill_dir``), a pool's crops are written to a temporary
file as they are decoded and mapped back, so building one holds a crop at a time in memory, not the
dataset. Unreadable files are skipped and counted; when more than
:data:`MAX_SKIPPED_SHARE` of the items are unreadable the dataset is refused.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO

import numpy as np

from search_space.resolve import mask_size_for
from worker.datasets.base import DatasetError, Item, UnreadableFileError
from worker.datasets.preprocess import crop_object, resize_image, resize_mask
from worker.datasets.splits import held_out_groups

log = logging.getLogger(__name__)

SOURCE_SIZE = 128
"""Side of the source pool's crops: twice the largest input size of the default search space."""
MAX_SKIPPED_SHARE = 0.05
"""Above this share of unreadable items the dataset is refused rather than silently shrunk."""


@dataclass(frozen=True)
class Pool:
    images: np.ndarray
    """``NxSxSx3`` uint8, test crops first."""
    masks: np.ndarray
    """``Nxmxm`` uint8 class ids."""
    groups: np.ndarray
    """``N`` int32 indices into ``group_names``."""
    group_names: tuple[str, ...]
    n_test: int
    skipped: int
    empty_masks: int
    skipped_examples: tuple[str, ...]


def build_source_pool(items: Sequence[Item], test_fraction: float, test_seed: int, where: str,
                      spill_dir: Path | None = None) -> Pool:
    """Decode and crop every item at :data:`SOURCE_SIZE` (masks too); with ``spill_dir``, into a file there.

    Raises :class:`DatasetError` on bad labels, too many failures, empty splits.
    """
    return build_pool(items, SOURCE_SIZE, test_fraction, test_seed, where, mask_size=SOURCE_SIZE, spill_dir=spill_dir)


def resize_pool(source: Pool, input_size: int, spill_dir: Path | None = None) -> Pool:
    """The pool at ``input_size`` from a source pool: same crops, order, groups and counts.

    With ``spill_dir`` the resized arrays live in an unlinked temporary file there (mapped), not in memory.
    """
    m = mask_size_for(input_size)
    n = len(source.images)
    images = _array((n, input_size, input_size, 3), spill_dir)
    masks = _array((n, m, m), spill_dir)
    for i in range(n):
        images[i] = resize_image(np.asarray(source.images[i]), input_size)
        masks[i] = resize_mask(np.asarray(source.masks[i]), m)
    return replace(source, images=images, masks=masks, groups=np.asarray(source.groups))


def _array(shape: tuple[int, ...], spill_dir: Path | None) -> np.ndarray:
    """A uint8 array of ``shape``: in memory, or mapped from an unlinked temporary file in ``spill_dir``."""
    if spill_dir is None or 0 in shape:
        return np.empty(shape, dtype=np.uint8)
    with tempfile.TemporaryFile(dir=spill_dir) as f:  # the mapping keeps the file until the array goes
        return np.memmap(f, dtype=np.uint8, mode="w+", shape=shape)


class _Crops:
    """Crops in the order they are decoded, with their groups: in lists, or appended to two (unlinked temporary)
    ``files``, images and masks, and mapped back, so that a large dataset's crops are never all in memory at once.
    Arrays mapped from the files stay valid once the files are closed."""

    def __init__(self, side: int, mask_side: int, files: tuple[IO[bytes], IO[bytes]] | None) -> None:
        self.side, self.mask_side = side, mask_side
        self.groups: list[str] = []
        self.n_test = 0
        self._lists: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
        self._files = files

    def add(self, image: np.ndarray, mask: np.ndarray, group: str, test: bool) -> None:
        self.groups.append(group)
        self.n_test += test
        if self._files is None:
            self._lists[0].append(image)
            self._lists[1].append(mask)
        else:
            self._files[0].write(np.ascontiguousarray(image, dtype=np.uint8).tobytes())
            self._files[1].write(np.ascontiguousarray(mask, dtype=np.uint8).tobytes())

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(N x S x S x 3 images, N x m x m masks)``; at least one crop must have been added."""
        n, s, m = len(self.groups), self.side, self.mask_side
        if self._files is None:
            return np.stack(self._lists[0]).reshape(n, s, s, 3), np.stack(self._lists[1]).reshape(n, m, m)
        for f in self._files:
            f.flush()
        return (np.memmap(self._files[0], dtype=np.uint8, mode="r", shape=(n, s, s, 3)),
                np.memmap(self._files[1], dtype=np.uint8, mode="r", shape=(n, m, m)))


def build_pool(
    items: Sequence[Item], input_size: int, test_fraction: float, test_seed: int, where: str,
    mask_size: int | None = None, spill_dir: Path | None = None,
) -> Pool:
    """Decode and crop every item at ``input_size``; raises :class:`DatasetError` on bad labels,
    too many failures, empty splits.

    The test split's items are decoded first (each split in listing order), so the crops come out in the
    pool's order and, with ``spill_dir``, go straight to a temporary file there instead of memory.
    """
    if len({it.group for it in items}) < 3:
        raise DatasetError(
            f"{where}: {len(items)} image(s) in {len({it.group for it in items})} group(s); at least 3 groups "
            "are needed for train, validation and test splits"
        )
    test_groups = held_out_groups([it.group for it in items], test_fraction, test_seed, "test")
    m = mask_size if mask_size is not None else mask_size_for(input_size)
    failures: list[str] = []
    empty = 0
    with ExitStack() as stack:
        files = None if spill_dir is None else (stack.enter_context(tempfile.TemporaryFile(dir=spill_dir)),
                                                stack.enter_context(tempfile.TemporaryFile(dir=spill_dir)))
        crops = _Crops(input_size, m, files)
        for item in sorted(items, key=lambda it: it.group not in test_groups):  # stable: test items first
            try:
                objects = item.load()
            except UnreadableFileError as exc:
                failures.append(str(exc))
                continue
            for obj in objects:
                crop = crop_object(obj.image, obj.mask, input_size, obj.box, mask_size=m)
                if crop is None:
                    empty += 1
                    continue
                crops.add(crop[0], crop[1], item.group, item.group in test_groups)
        _check_failures(failures, len(items), where)
        if crops.n_test == 0 or crops.n_test == len(crops.groups):
            which = "test" if crops.n_test == 0 else "training"
            raise DatasetError(f"{where}: the {which} split is empty (no object crops; expected labelled objects)")
        images, masks = crops.arrays()
    names = tuple(sorted(set(crops.groups)))
    index = {g: i for i, g in enumerate(names)}
    return Pool(
        images=images,
        masks=masks,
        groups=np.array([index[g] for g in crops.groups], dtype=np.int32),
        group_names=names,
        n_test=crops.n_test,
        skipped=len(failures),
        empty_masks=empty,
        skipped_examples=tuple(failures[:5]),
    )


def _check_failures(failures: list[str], n_items: int, where: str) -> None:
    if not failures:
        return
    if len(failures) > MAX_SKIPPED_SHARE * n_items:
        raise DatasetError(
            f"{where}: {len(failures)} of {n_items} files are unreadable (more than {MAX_SKIPPED_SHARE:.0%}); "
            f"first: {failures[0]}"
        )
    log.warning("%s: skipped %d unreadable of %d items; first: %s", where, len(failures), n_items, failures[0])
