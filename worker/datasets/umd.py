"""UMD part-affordance dataset (Myers et al. 2015), in its published layout::

    <path>/tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg
    <path>/tools/<obj>_<nn>/<obj>_<nn>_<idx>_label.mat     (key ``gt_label``, HxW ids)

Affordance ids: 1 grasp, 2 cut, 3 scoop, 4 contain, 5 pound, 6 support, 7 wrap-grasp.
grasp and wrap-grasp become *grasp*, the rest *dont_grasp*. Each image holds one object,
cropped from its label's bounding box. The split group is the object instance
(``<obj>_<nn>``): all views of one instance fall in the same split, so the test split
holds instances never seen in training. The layout itself is :data:`core.datasets.layouts.UMD`.
"""

from __future__ import annotations

from pathlib import Path

from core.datasets.layouts import UMD, UMD_LABEL_KEY
from worker.datasets.base import Item
from worker.datasets.files import layout_items

AFFORDANCE_IDS: dict[int, str] = dict(UMD.affordance_ids)
GRASP_IDS = UMD.grasp_ids
KNOWN_IDS = UMD.known_ids
LABEL_KEY = UMD_LABEL_KEY
LAYOUT = UMD.description


def list_items(root: Path | None) -> list[Item]:
    return layout_items(UMD.kind, root)
