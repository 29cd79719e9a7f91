"""IIT-AFF (Nguyen et al. 2017), in its published layout::

    <path>/rgb/<stem>.jpg
    <path>/affordances_labels/<stem>.txt   (H lines of W whitespace-separated ids)
    <path>/object_labels/<stem>.txt        (optional; one object per line: class x1 y1 x2 y2)

Affordance ids: 1 contain, 2 cut, 3 display, 4 engine, 5 grasp, 6 hit, 7 pound,
8 support, 9 w-grasp. grasp and w-grasp become *grasp*, the rest *dont_grasp*. With
object boxes, every box is one crop (the box, clipped to the image); without them the
image's label foreground is one crop. The split group is the image stem. The layout
itself is :data:`core.datasets.layouts.IIT_AFF`.
"""

from __future__ import annotations

from pathlib import Path

from core.datasets.layouts import IIT_AFF, read_boxes
from worker.datasets.base import Item
from worker.datasets.files import layout_items

__all__ = ["AFFORDANCE_IDS", "GRASP_IDS", "KNOWN_IDS", "LAYOUT", "list_items", "read_boxes"]

AFFORDANCE_IDS: dict[int, str] = dict(IIT_AFF.affordance_ids)
GRASP_IDS = IIT_AFF.grasp_ids
KNOWN_IDS = IIT_AFF.known_ids
LAYOUT = IIT_AFF.description


def list_items(root: Path | None) -> list[Item]:
    return layout_items(IIT_AFF.kind, root)
