"""The generic ``folder`` layout: image/mask pairs already in the three-class scheme::

    <path>/images/<stem>.png|.jpg|.jpeg   (RGB; any mode PIL converts to RGB)
    <path>/masks/<stem>.png               (single channel, 0 background, 1 grasp, 2 dont_grasp)

Each pair is one object, cropped from the mask's foreground; the split group is the stem.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from worker.datasets.base import DatasetError, Item, RawObject, UnreadableFileError
from worker.datasets.files import check_same_size, read_label_png, read_rgb, require_dir
from worker.datasets.preprocess import check_three_class

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
LAYOUT = "images/<stem>.png|jpg with masks/<stem>.png holding 0 background, 1 grasp, 2 dont_grasp"


def list_items(root: Path | None) -> list[Item]:
    root = require_dir(root, f"the image/mask folder ({LAYOUT})")
    images_dir, masks_dir = root / "images", root / "masks"
    for d in (images_dir, masks_dir):
        if not d.is_dir():
            raise DatasetError(f"{root}: expected an '{d.name}' directory ({LAYOUT})")
    items = [
        Item(key=str(img), group=img.stem, load=partial(_load, img, masks_dir / f"{img.stem}.png"))
        for img in sorted(images_dir.iterdir())
        if img.suffix.lower() in IMAGE_SUFFIXES
    ]
    if not items:
        raise DatasetError(f"{images_dir}: no images found (expected {LAYOUT})")
    return items


def _load(image_path: Path, mask_path: Path) -> list[RawObject]:
    if not mask_path.is_file():
        raise UnreadableFileError(f"{mask_path}: missing mask for {image_path.name}")
    label = read_label_png(mask_path)
    image = read_rgb(image_path)
    check_same_size(image, label, image_path, mask_path)
    return [RawObject(image=image, mask=check_three_class(label, str(mask_path)))]
