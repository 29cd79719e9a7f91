"""IIT-AFF (Nguyen et al. 2017), in its published layout::

    <path>/rgb/<stem>.jpg
    <path>/affordances_labels/<stem>.txt   (H lines of W whitespace-separated ids)
    <path>/object_labels/<stem>.txt        (optional; one object per line: class x1 y1 x2 y2)

Affordance ids: 1 contain, 2 cut, 3 display, 4 engine, 5 grasp, 6 hit, 7 pound,
8 support, 9 w-grasp. grasp and w-grasp become *grasp*, the rest *dont_grasp*. With
object boxes, every box is one crop (the box, clipped to the image); without them the
image's label foreground is one crop. The split group is the image stem.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from worker.datasets.base import Item, RawObject, UnreadableFileError
from worker.datasets.files import (
    check_same_size,
    image_files,
    read_int_grid,
    read_rgb,
    require_dir,
    require_items,
    require_label,
    require_subdirs,
)
from worker.datasets.preprocess import to_three_class

AFFORDANCE_IDS: dict[int, str] = {
    1: "contain", 2: "cut", 3: "display", 4: "engine", 5: "grasp", 6: "hit", 7: "pound", 8: "support", 9: "w-grasp",
}
GRASP_IDS = frozenset({5, 9})
KNOWN_IDS = frozenset(AFFORDANCE_IDS)
LAYOUT = "rgb/<stem>.jpg with affordances_labels/<stem>.txt (and optionally object_labels/<stem>.txt)"


def list_items(root: Path | None) -> list[Item]:
    root = require_dir(root, f"the IIT-AFF root ({LAYOUT})")
    rgb_dir, label_dir = require_subdirs(root, ("rgb", "affordances_labels"), LAYOUT)
    boxes_dir = root / "object_labels"
    items = [
        Item(key=str(rgb), group=rgb.stem,
             load=partial(_load, rgb, label_dir / f"{rgb.stem}.txt", boxes_dir / f"{rgb.stem}.txt"))
        for rgb in image_files(rgb_dir)
    ]
    return require_items(items, rgb_dir, LAYOUT)


def read_boxes(path: Path) -> list[tuple[int, int, int, int]]:
    """Object boxes ``(x1, y1, x2, y2)`` from an ``object_labels`` file (``class x1 y1 x2 y2`` per line)."""
    boxes = []
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise UnreadableFileError(f"{path}: cannot read object boxes ({exc})") from None
    for n, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            _cls, x1, y1, x2, y2 = (int(float(f)) for f in fields)
        except ValueError:
            raise UnreadableFileError(f"{path}:{n}: expected 'class x1 y1 x2 y2' (got {line.strip()!r})") from None
        if x2 < x1 or y2 < y1:
            raise UnreadableFileError(f"{path}:{n}: box corners must satisfy x1 <= x2 and y1 <= y2")
        boxes.append((x1, y1, x2, y2))
    return boxes


def _load(rgb: Path, label_path: Path, boxes_path: Path) -> list[RawObject]:
    require_label(label_path, rgb, "affordance label file")
    label = read_int_grid(label_path)
    image = read_rgb(rgb)
    check_same_size(image, label, rgb, label_path)
    mask = to_three_class(label, GRASP_IDS, KNOWN_IDS, str(label_path))
    if not boxes_path.is_file():
        return [RawObject(image=image, mask=mask)]
    return [RawObject(image=image, mask=mask, box=box) for box in read_boxes(boxes_path)]
