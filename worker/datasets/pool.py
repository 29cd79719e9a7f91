"""Decoding a dataset once into its *pool*: every object crop at one input size.

The pool holds the test crops first, then the training crops (validation is held out
of the latter later, per recipe seed). Unreadable files are skipped and counted; when
more than :data:`MAX_SKIPPED_SHARE` of the items are unreadable the dataset is refused.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from worker.datasets.base import DatasetError, Item, UnreadableFileError
from worker.datasets.preprocess import crop_object, mask_size_for
from worker.datasets.splits import held_out_groups

log = logging.getLogger(__name__)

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


def build_pool(items: Sequence[Item], input_size: int, test_fraction: float, test_seed: int, where: str) -> Pool:
    """Decode and crop every item; raises :class:`DatasetError` on bad labels, too many failures, empty splits."""
    if len({it.group for it in items}) < 3:
        raise DatasetError(
            f"{where}: {len(items)} image(s) in {len({it.group for it in items})} group(s); at least 3 groups "
            "are needed for train, validation and test splits"
        )
    test_groups = held_out_groups([it.group for it in items], test_fraction, test_seed, "test")
    m = mask_size_for(input_size)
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
            crop = crop_object(obj.image, obj.mask, input_size, obj.box)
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
