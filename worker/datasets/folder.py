"""The generic ``folder`` layout: image/mask pairs already in the three-class scheme::

    <path>/images/<stem>.png|.jpg|.jpeg   (RGB; any mode PIL converts to RGB)
    <path>/masks/<stem>.png               (single channel, 0 background, 1 grasp, 2 dont_grasp)

Each pair is one object, cropped from the mask's foreground; the split group is the stem.
The layout itself is :data:`core.datasets.layouts.FOLDER`.
"""

from __future__ import annotations

from pathlib import Path

from core.datasets.layouts import FOLDER
from worker.datasets.base import Item
from worker.datasets.files import layout_items

LAYOUT = FOLDER.description


def list_items(root: Path | None) -> list[Item]:
    return layout_items(FOLDER.kind, root)
