"""Shared types of the dataset readers: errors, raw samples, preprocessed splits.

A reader (``synthetic``, ``umd``, ``iit``, ``folder``) lists :class:`Item` objects,
one per source image. Loading an item decodes its files and returns the objects it
holds, each as a full-resolution RGB image, a three-class mask and an optional box.
Preprocessing turns every object into one square crop; the cache stores the crops.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from core.datasets.layouts import BACKGROUND, DONT_GRASP, GRASP, DatasetError, UnreadableFileError

__all__ = ["BACKGROUND", "DONT_GRASP", "GRASP", "DatasetError", "Item", "RawObject", "SplitArrays", "Splits",
           "UnreadableFileError"]


@dataclass(frozen=True)
class RawObject:
    """One object in a source image: RGB ``HxWx3`` uint8, three-class ``HxW`` uint8 mask, optional box.

    ``box`` is ``(x1, y1, x2, y2)`` in pixels, inclusive; ``None`` means "the bounding box of
    the mask's foreground".
    """

    image: np.ndarray
    mask: np.ndarray
    box: tuple[int, int, int, int] | None = None


@dataclass(frozen=True)
class Item:
    """One source image: ``key`` names it in messages, ``group`` keeps related images in one split."""

    key: str
    group: str
    load: Callable[[], list[RawObject]]


@dataclass(frozen=True)
class SplitArrays:
    """One split: ``images`` uint8 ``NxSxSx3`` (NHWC) and ``masks`` uint8 ``Nxmxm`` of class ids."""

    images: np.ndarray
    masks: np.ndarray

    def __len__(self) -> int:
        return int(self.images.shape[0])


@dataclass(frozen=True)
class Splits:
    """Train / validation / test crops of one dataset at one input size.

    ``skipped`` counts source files that could not be decoded and were left out;
    ``source`` says where the data came from (dataset kind, path, cache directory).
    """

    train: SplitArrays
    val: SplitArrays
    test: SplitArrays
    skipped: int
    source: str
    input_size: int
    mask_size: int
    empty_masks: int = 0
    skipped_examples: tuple[str, ...] = field(default_factory=tuple)
    decoded: bool = False
    """True when this call decoded the dataset; False when it came from the cache."""
