"""UMD part-affordance dataset (Myers et al. 2015), in its published layout::

    <path>/tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg
    <path>/tools/<obj>_<nn>/<obj>_<nn>_<idx>_label.mat     (key ``gt_label``, HxW ids)

Affordance ids: 1 grasp, 2 cut, 3 scoop, 4 contain, 5 pound, 6 support, 7 wrap-grasp.
grasp and wrap-grasp become *grasp*, the rest *dont_grasp*. Each image holds one object,
cropped from its label's bounding box. The split group is the object instance
(``<obj>_<nn>``): all views of one instance fall in the same split, so the test split
holds instances never seen in training.
"""

from __future__ import annotations

import re
from functools import partial
from pathlib import Path

import numpy as np
import scipy.io

from worker.datasets.base import DatasetError, Item, RawObject, UnreadableFileError
from worker.datasets.files import check_same_size, read_rgb, require_dir, require_items, require_label, require_subdirs
from worker.datasets.preprocess import to_three_class

AFFORDANCE_IDS: dict[int, str] = {
    1: "grasp", 2: "cut", 3: "scoop", 4: "contain", 5: "pound", 6: "support", 7: "wrap-grasp",
}
GRASP_IDS = frozenset({1, 7})
KNOWN_IDS = frozenset(AFFORDANCE_IDS)
LABEL_KEY = "gt_label"
_RGB = re.compile(r"^(?P<inst>[A-Za-z]+_\d+)_(?P<idx>\d+)_rgb\.(jpg|jpeg|png)$")
LAYOUT = "tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg with <obj>_<nn>_<idx>_label.mat"


def list_items(root: Path | None) -> list[Item]:
    root = require_dir(root, f"the UMD part-affordance root ({LAYOUT})")
    (tools,) = require_subdirs(root, ("tools",), LAYOUT)
    items: list[Item] = []
    for inst_dir in sorted(p for p in tools.iterdir() if p.is_dir()):
        for rgb in sorted(inst_dir.iterdir()):
            m = _RGB.match(rgb.name)
            if m is None:
                continue
            label = rgb.with_name(f"{m['inst']}_{m['idx']}_label.mat")
            items.append(Item(key=str(rgb), group=inst_dir.name, load=partial(_load, rgb, label)))
    return require_items(items, tools, LAYOUT)


def _load(rgb: Path, label_path: Path) -> list[RawObject]:
    require_label(label_path, rgb, "label file")
    try:
        data = scipy.io.loadmat(label_path, variable_names=[LABEL_KEY])
    except Exception as exc:  # scipy raises MatReadError, ValueError, OSError... on bad files
        raise UnreadableFileError(f"{label_path}: cannot read MATLAB file ({exc})") from None
    if LABEL_KEY not in data:
        raise UnreadableFileError(f"{label_path}: no '{LABEL_KEY}' variable")
    label = np.asarray(data[LABEL_KEY])
    if label.ndim != 2 or not np.issubdtype(label.dtype, np.number):
        raise UnreadableFileError(f"{label_path}: '{LABEL_KEY}' must be a 2-D numeric array (got {label.shape})")
    image = read_rgb(rgb)
    check_same_size(image, label, rgb, label_path)
    if not np.array_equal(label, np.round(label)):
        raise DatasetError(f"{label_path}: '{LABEL_KEY}' must hold integer affordance ids")
    mask = to_three_class(label.astype(np.int64), GRASP_IDS, KNOWN_IDS, str(label_path))
    return [RawObject(image=image, mask=mask)]
