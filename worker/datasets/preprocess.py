"""The paper's preprocessing: object crop, zero padding to a square, resize.

An object's crop is its bounding box (from the mask's foreground, or a given box);
the crop is padded with zeros to a centred square (image and mask alike: padding is
background), then the image is resized bilinearly to the network's input size and the
mask with nearest neighbour to the mask size (the logits' side, ``ceil(S / 2)``).
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from core.datasets.layouts import check_three_class, clip_box, foreground_box, to_three_class
from search_space.resolve import mask_size_for

__all__ = ["check_three_class", "clip_box", "crop_object", "foreground_box", "pad_to_square", "resize_image",
           "resize_mask", "to_three_class"]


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
