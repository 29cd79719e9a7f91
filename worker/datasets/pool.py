"""Decoding a dataset once into its *source pool*, and the pool of each input size from it.

A pool holds the test crops first, then the training crops (validation is held out of
the latter later, per recipe seed). The source pool is every object crop, padded to a
square, at :data:`SOURCE_SIZE` pixels with its mask at the same size: the dataset's
files are decoded once for it. The pool of an input size S is the source pool resized
(images bilinearly to S, masks with nearest neighbour to ``ceil(S / 2)``), without
touching the files again. Unreadable files are skipped and counted; when more than
:data:`MAX_SKIPPED_SHARE` of the items are unreadable the dataset is refused.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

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


def build_source_pool(items: Sequence[Item], test_fraction: float, test_seed: int, where: str) -> Pool:
    """Decode and crop every item at :data:`SOURCE_SIZE` (masks too).

    Raises :class:`DatasetError` on bad labels, too many failures, empty splits.
    """
    return build_pool(items, SOURCE_SIZE, test_fraction, test_seed, where, mask_size=SOURCE_SIZE)


def resize_pool(source: Pool, input_size: int) -> Pool:
    """The pool at ``input_size`` from a source pool: same crops, order, groups and counts."""
    m = mask_size_for(input_size)
    n = len(source.images)
    images = np.empty((n, input_size, input_size, 3), dtype=np.uint8)
    masks = np.empty((n, m, m), dtype=np.uint8)
    for i in range(n):
        images[i] = resize_image(np.asarray(source.images[i]), input_size)
        masks[i] = resize_mask(np.asarray(source.masks[i]), m)
    return replace(source, images=images, masks=masks, groups=np.asarray(source.groups))


def build_pool(
    items: Sequence[Item], input_size: int, test_fraction: float, test_seed: int, where: str,
    mask_size: int | None = None,
) -> Pool:
    """Decode and crop every item at ``input_size``; raises :class:`DatasetError` on bad labels,
    too many failures, empty splits."""
    if len({it.group for it in items}) < 3:
        raise DatasetError(
            f"{where}: {len(items)} image(s) in {len({it.group for it in items})} group(s); at least 3 groups "
            "are needed for train, validation and test splits"
        )
    test_groups = held_out_groups([it.group for it in items], test_fraction, test_seed, "test")
    m = mask_size if mask_size is not None else mask_size_for(input_size)
    crops: dict[bool, list[tuple[np.ndarray, np.ndarray, str]]] = {True: [], False: []}
    failures: list[str] = []
    empty = 0
    for item in items:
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
            crops[item.group in test_groups].append((crop[0], crop[1], item.group))
    _check_failures(failures, len(items), where)
    ordered = crops[True] + crops[False]
    if not crops[True] or not crops[False]:
        which = "test" if not crops[True] else "training"
        raise DatasetError(f"{where}: the {which} split is empty (no object crops; expected labelled objects)")
    names = tuple(sorted({g for _, _, g in ordered}))
    index = {g: i for i, g in enumerate(names)}
    return Pool(
        images=np.stack([c[0] for c in ordered]).reshape(len(ordered), input_size, input_size, 3),
        masks=np.stack([c[1] for c in ordered]).reshape(len(ordered), m, m),
        groups=np.array([index[c[2]] for c in ordered], dtype=np.int32),
        group_names=names,
        n_test=len(crops[True]),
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
