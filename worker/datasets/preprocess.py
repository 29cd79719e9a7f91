"""The paper's preprocessing: object crop, zero padding to a square, resize.

An object's crop is its bounding box (from the mask's foreground, or a given box);
the crop is padded with zeros to a centred square (image and mask alike: padding is
background), then the image is resized bilinearly to the network's input size and the
mask with nearest neighbour to the mask size (the logits' side, ``ceil(S / 2)``).
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from search_space.resolve import mask_size_for
from worker.datasets.base import BACKGROUND, DONT_GRASP, GRASP, DatasetError


def to_three_class(label: np.ndarray, grasp_ids: frozenset[int], known_ids: frozenset[int], where: str) -> np.ndarray:
    """Map a dataset's affordance ids to background (0), grasp (1), dont_grasp (2).

    0 stays background, ids in ``grasp_ids`` become grasp, every other id in ``known_ids``
    becomes dont_grasp; any other value is a :class:`DatasetError` naming ``where``.
    """
    values = np.unique(label)
    unknown = [int(v) for v in values if v != 0 and int(v) not in known_ids]
    if unknown:
        raise DatasetError(
            f"{where}: label ids {unknown} are outside the known ids 0 (background), {sorted(known_ids)}"
        )
    lut = np.zeros(max(known_ids) + 1, dtype=np.uint8)
    for i in known_ids:
        lut[i] = GRASP if i in grasp_ids else DONT_GRASP
    return lut[label.astype(np.int64)]


def check_three_class(mask: np.ndarray, where: str) -> np.ndarray:
    """A mask that is already in the three-class scheme: values must be 0, 1 or 2."""
    bad = [int(v) for v in np.unique(mask) if v not in (BACKGROUND, GRASP, DONT_GRASP)]
    if bad:
        raise DatasetError(f"{where}: mask values {bad} are outside 0 (background), 1 (grasp), 2 (dont_grasp)")
    return mask.astype(np.uint8)


def foreground_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """Inclusive ``(x1, y1, x2, y2)`` of the nonzero pixels, or ``None`` for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1])


def clip_box(box: tuple[int, int, int, int], height: int, width: int) -> tuple[int, int, int, int] | None:
    """The box clipped to the image, or ``None`` when nothing of it is inside."""
    x1, y1, x2, y2 = box
    x1, y1 = max(x1, 0), max(y1, 0)
    x2, y2 = min(x2, width - 1), min(y2, height - 1)
    if x2 < x1 or y2 < y1:
        return None
    return x1, y1, x2, y2


def pad_to_square(array: np.ndarray) -> np.ndarray:
    """Zero-pad the two leading axes to a centred square (the extra pixel of an odd gap goes after)."""
    h, w = array.shape[:2]
    side = max(h, w)
    top, left = (side - h) // 2, (side - w) // 2
    out = np.zeros((side, side, *array.shape[2:]), dtype=array.dtype)
    out[top : top + h, left : left + w] = array
    return out


def resize_image(image: np.ndarray, size: int) -> np.ndarray:
    """Bilinear resize of an ``HxWx3`` uint8 image to ``sizexsize``."""
    return np.asarray(Image.fromarray(image).resize((size, size), Image.Resampling.BILINEAR))


def resize_mask(mask: np.ndarray, size: int) -> np.ndarray:
    """Nearest-neighbour resize of an ``HxW`` uint8 mask to ``sizexsize`` (ids are never blended)."""
    return np.asarray(Image.fromarray(mask).resize((size, size), Image.Resampling.NEAREST))


def crop_object(
    image: np.ndarray, mask: np.ndarray, input_size: int, box: tuple[int, int, int, int] | None = None,
    mask_size: int | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """One object → (``SxSx3`` image, ``mxm`` mask); ``m = ceil(S / 2)`` unless ``mask_size`` is given.

    ``None`` when there is no object.
    """
    h, w = mask.shape
    box = foreground_box(mask) if box is None else clip_box(box, h, w)
    if box is None:
        return None
    x1, y1, x2, y2 = box
    crop_image = pad_to_square(image[y1 : y2 + 1, x1 : x2 + 1])
    crop_mask = pad_to_square(mask[y1 : y2 + 1, x1 : x2 + 1])
    m = mask_size if mask_size is not None else mask_size_for(input_size)
    return resize_image(crop_image, input_size), resize_mask(crop_mask, m)
