"""The generic ``folder`` layout: image/mask pairs already in the three-class scheme::

    <path>/images/<stem>.png|.jpg|.jpeg   (RGB; any mode PIL converts to RGB)
    <path>/masks/<stem>.png               (single channel, 0 background, 1 grasp, 2 dont_grasp)

Each pair is one object, cropped from the mask's foreground; the split group is the stem.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from worker.datasets.base import Item, RawObject
from worker.datasets.files import (
    check_same_size,
    image_files,
    read_label_png,
    read_rgb,
    require_dir,
    require_items,
    require_label,
    require_subdirs,
)
from worker.datasets.preprocess import check_three_class

LAYOUT = "images/<stem>.png|jpg with masks/<stem>.png holding 0 background, 1 grasp, 2 dont_grasp"


def list_items(root: Path | None) -> list[Item]:
    root = require_dir(root, f"the image/mask folder ({LAYOUT})")
    images_dir, masks_dir = require_subdirs(root, ("images", "masks"), LAYOUT)
    items = [Item(key=str(img), group=img.stem, load=partial(_load, img, masks_dir / f"{img.stem}.png"))
             for img in image_files(images_dir)]
    return require_items(items, images_dir, LAYOUT)


def _load(image_path: Path, mask_path: Path) -> list[RawObject]:
    require_label(mask_path, image_path, "mask")
    label = read_label_png(mask_path)
    image = read_rgb(image_path)
    check_same_size(image, label, image_path, mask_path)
    return [RawObject(image=image, mask=check_three_class(label, str(mask_path)))]
