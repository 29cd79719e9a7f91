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
    """One split: rows of uint8 ``NxSxSx3`` (NHWC) images and uint8 ``Nxmxm`` masks of class ids.

    ``source_images`` and ``source_masks`` are the arrays the rows are in (a memory-mapped pool, or
    any arrays); ``rows`` picks the split's rows out of them, in order (``None``: all of them). A
    split of a cached pool is described, not copied: :attr:`images` and :attr:`masks` gather a
    dense copy on every access (for tests and small uses); training reads the rows per batch
    (:class:`worker.tensor_data.TensorData`).
    """

    source_images: np.ndarray
    source_masks: np.ndarray
    rows: np.ndarray | None = None

    def __post_init__(self) -> None:
        if len(self.source_images) != len(self.source_masks):
            raise ValueError(f"{len(self.source_images)} images but {len(self.source_masks)} masks")
        if self.rows is not None:
            object.__setattr__(self, "rows", np.asarray(self.rows, dtype=np.int64).reshape(-1))

    def __len__(self) -> int:
        return int(self.source_images.shape[0]) if self.rows is None else len(self.rows)

    @property
    def images(self) -> np.ndarray:
        """The split's images, ``len(self) x S x S x 3`` (a gathered copy unless ``rows`` is ``None``)."""
        return self.source_images if self.rows is None else np.take(self.source_images, self.rows, axis=0)

    @property
    def masks(self) -> np.ndarray:
        """The split's masks, ``len(self) x m x m`` (a gathered copy unless ``rows`` is ``None``)."""
        return self.source_masks if self.rows is None else np.take(self.source_masks, self.rows, axis=0)

    def row_index(self) -> np.ndarray:
        """The split's rows in the source arrays (int64)."""
        return np.arange(len(self), dtype=np.int64) if self.rows is None else self.rows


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
