"""The Fig. 5-style picture: test crops with their ground-truth and predicted affordance maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

PALETTE = np.array([[0, 0, 0], [40, 200, 60], [220, 50, 40]], dtype=np.uint8)
"""background black, grasp green, dont_grasp red."""
TILE = 128
ALPHA = 0.55


def _tile(image: np.ndarray) -> np.ndarray:
    return np.asarray(Image.fromarray(image).resize((TILE, TILE), Image.Resampling.NEAREST))


def overlay(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The image with the mask's class colours blended over its foreground pixels."""
    big = _tile(image).astype(np.float32)
    m = np.asarray(Image.fromarray(mask).resize((TILE, TILE), Image.Resampling.NEAREST))
    colours = PALETTE[m].astype(np.float32)
    fg = (m > 0)[..., None]
    return np.where(fg, (1 - ALPHA) * big + ALPHA * colours, big).astype(np.uint8)


def save_overlay(images: np.ndarray, targets: np.ndarray, preds: np.ndarray, path: Path, rows: int = 6) -> None:
    """A grid with one example per row: input, ground truth overlay, prediction overlay, prediction map."""
    n = min(rows, len(images))
    picks = np.linspace(0, len(images) - 1, n).astype(int) if n else np.array([], dtype=int)
    grid = [
        np.concatenate([_tile(images[i]), overlay(images[i], targets[i]), overlay(images[i], preds[i]),
                        _tile(PALETTE[preds[i]])], axis=1)
        for i in picks
    ]
    tmp = path.with_suffix(".png.tmp")
    Image.fromarray(np.concatenate(grid, axis=0)).save(tmp, format="PNG")
    tmp.replace(path)
