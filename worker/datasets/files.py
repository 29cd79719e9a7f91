"""Items of the published layouts: :mod:`core.datasets.layouts` pairs and decodes the files, this turns them into items.

The decoders are re-exported here for the readers and tests that name them.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from core.datasets.layouts import (
    IMAGE_SUFFIXES,
    Source,
    check_same_size,
    decode,
    image_files,
    list_sources,
    read_int_grid,
    read_label_png,
    read_rgb,
    require_dir,
    require_subdirs,
)
from worker.datasets.base import DatasetError, Item, RawObject

__all__ = ["IMAGE_SUFFIXES", "check_same_size", "image_files", "layout_items", "read_int_grid", "read_label_png",
           "read_rgb", "require_dir", "require_items", "require_subdirs"]


def layout_items(kind: str, root: Path | None) -> list[Item]:
    """One item per source image of the ``kind`` tree at ``root``; loading it decodes its files."""
    return [Item(key=str(source.image), group=source.group, load=partial(load_objects, kind, source))
            for source in list_sources(kind, root)]


def load_objects(kind: str, source: Source) -> list[RawObject]:
    """The objects of one source: one per box when it has boxes, else the mask's foreground."""
    decoded = decode(kind, source)
    if decoded.boxes is None:
        return [RawObject(image=decoded.image, mask=decoded.mask)]
    return [RawObject(image=decoded.image, mask=decoded.mask, box=box) for box in decoded.boxes]


def require_items(items: list[Item], where: Path, layout: str) -> list[Item]:
    """``items``, or a :class:`DatasetError` saying ``where`` holds no images."""
    if not items:
        raise DatasetError(f"{where}: no images found (expected {layout})")
    return items
