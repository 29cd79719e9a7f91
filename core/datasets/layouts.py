"""The published dataset layouts, and the rules every reader of them shares (torch-free).

Which files of a UMD, IIT-AFF or ``folder`` tree pair up, how their labels decode, which
label values are known and how they map to the paper's three classes (0 background,
1 grasp, 2 dont_grasp), how an object's crop box is found, and how groups are assigned
to splits (:mod:`core.datasets.splits`). The worker's readers (``worker/datasets``) load training data with these; the
API validates an uploaded dataset with the very same rules (``core.datasets.check``), so
an upload that passes is one the worker can train on.

- UMD: ``tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg`` + ``<obj>_<nn>_<idx>_label.mat``
  (``gt_label``); group: the object instance ``<obj>_<nn>``.
- IIT-AFF: ``rgb/<stem>.jpg`` + ``affordances_labels/<stem>.txt`` (+ optional
  ``object_labels/<stem>.txt``, one ``class x1 y1 x2 y2`` box per object); group: the stem.
- folder: ``images/<stem>.png|jpg`` + ``masks/<stem>.png`` (0, 1, 2); group: the stem.

Every error names the file: :class:`DatasetError` for a dataset that cannot be used as
it is, :class:`UnreadableFileError` for one source file that cannot be decoded.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io
from PIL import Image, UnidentifiedImageError

from core.datasets.splits import DEFAULT_TEST_FRACTION, held_out_groups, split_counts
from search_space.classes import BACKGROUND, CLASS_NAMES, DONT_GRASP, GRASP

__all__ = ["BACKGROUND", "CLASS_NAMES", "DEFAULT_TEST_FRACTION", "DONT_GRASP", "FOLDER", "GRASP", "IIT_AFF",
           "LAYOUTS", "UMD", "DatasetError", "Decoded", "Layout", "Source", "UnreadableFileError", "check_same_size",
           "check_three_class", "clip_box", "decode", "foreground_box", "held_out_groups", "image_files",
           "label_files", "list_sources", "object_boxes", "read_boxes", "read_int_grid", "read_label_png",
           "read_rgb", "read_umd_label", "require_dir", "require_subdirs", "split_counts", "to_three_class"]

IMAGE_SUFFIXES: tuple[str, ...] = (".png", ".jpg", ".jpeg")
Box = tuple[int, int, int, int]


class DatasetError(ValueError):
    """A dataset that cannot be used; the message names the file or directory and what was expected."""


class UnreadableFileError(Exception):
    """One source file that cannot be decoded; the loader skips its item and counts it."""


@dataclass(frozen=True)
class Layout:
    """One published layout: its description and its affordance ids (``{}``: already three-class)."""

    kind: str
    description: str
    affordance_ids: Mapping[int, str]
    grasp_ids: frozenset[int]

    @property
    def known_ids(self) -> frozenset[int]:
        return frozenset(self.affordance_ids)


UMD = Layout(
    "umd", "tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg with <obj>_<nn>_<idx>_label.mat",
    {1: "grasp", 2: "cut", 3: "scoop", 4: "contain", 5: "pound", 6: "support", 7: "wrap-grasp"},
    frozenset({1, 7}),
)
IIT_AFF = Layout(
    "iit_aff", "rgb/<stem>.jpg with affordances_labels/<stem>.txt (and optionally object_labels/<stem>.txt)",
    {1: "contain", 2: "cut", 3: "display", 4: "engine", 5: "grasp", 6: "hit", 7: "pound", 8: "support",
     9: "w-grasp"},
    frozenset({5, 9}),
)
FOLDER = Layout(
    "folder", "images/<stem>.png|jpg with masks/<stem>.png holding 0 background, 1 grasp, 2 dont_grasp", {},
    frozenset(),
)
LAYOUTS: dict[str, Layout] = {layout.kind: layout for layout in (UMD, IIT_AFF, FOLDER)}
UMD_LABEL_KEY = "gt_label"
_UMD_RGB = re.compile(r"^(?P<inst>[A-Za-z]+_\d+)_(?P<idx>\d+)_rgb\.(jpg|jpeg|png)$")
_UMD_LABEL = re.compile(r"^(?P<inst>[A-Za-z]+_\d+)_(?P<idx>\d+)_label\.mat$")


@dataclass(frozen=True)
class Source:
    """One source image of a layout: its label file, its split group, and (IIT-AFF) its boxes file."""

    image: Path
    label: Path
    group: str
    boxes: Path | None = None


@dataclass(frozen=True)
class Decoded:
    """A decoded source: ``HxWx3`` uint8 RGB, ``HxW`` uint8 three-class mask, object boxes (``None``: the mask's)."""

    image: np.ndarray
    mask: np.ndarray
    boxes: list[Box] | None = None


# -- listing --------------------------------------------------------------------------------
def list_sources(kind: str, root: Path | None) -> list[Source]:
    """The source images of the ``kind`` tree at ``root``, paired with their label files (not decoded).

    A missing root or subdirectory, or a tree without images, is a :class:`DatasetError`;
    a missing label file is found when the source is decoded.
    """
    layout = LAYOUTS[kind]
    if kind == "umd":
        root = require_dir(root, f"the UMD part-affordance root ({layout.description})")
        (tools,) = require_subdirs(root, ("tools",), layout.description)
        sources = []
        for inst_dir in sorted(p for p in tools.iterdir() if p.is_dir()):
            for rgb in sorted(inst_dir.iterdir()):
                m = _UMD_RGB.match(rgb.name)
                if m is not None:
                    label = rgb.with_name(f"{m['inst']}_{m['idx']}_label.mat")
                    sources.append(Source(rgb, label, inst_dir.name))
        return require_sources(sources, tools, layout.description)
    if kind == "iit_aff":
        root = require_dir(root, f"the IIT-AFF root ({layout.description})")
        rgb_dir, label_dir = require_subdirs(root, ("rgb", "affordances_labels"), layout.description)
        sources = [Source(rgb, label_dir / f"{rgb.stem}.txt", rgb.stem, root / "object_labels" / f"{rgb.stem}.txt")
                   for rgb in image_files(rgb_dir)]
        return require_sources(sources, rgb_dir, layout.description)
    root = require_dir(root, f"the image/mask folder ({layout.description})")
    images_dir, masks_dir = require_subdirs(root, ("images", "masks"), layout.description)
    sources = [Source(img, masks_dir / f"{img.stem}.png", img.stem) for img in image_files(images_dir)]
    return require_sources(sources, images_dir, layout.description)


def label_files(kind: str, root: Path) -> list[Path]:
    """Every label (and IIT-AFF box) file of the ``kind`` tree at ``root``: what a source may pair with."""
    if kind == "umd":
        return sorted(p for p in (root / "tools").glob("*/*") if _UMD_LABEL.match(p.name))
    if kind == "iit_aff":
        return sorted(p for sub in ("affordances_labels", "object_labels") if (root / sub).is_dir()
                      for p in (root / sub).iterdir() if p.suffix == ".txt")
    return sorted(p for p in (root / "masks").iterdir() if p.suffix.lower() == ".png")


def require_dir(path: Path | None, what: str) -> Path:
    if path is None:
        raise DatasetError(f"{what}: the dataset has no path (expected the directory of its files)")
    if not path.is_dir():
        raise DatasetError(f"{path}: no such directory (expected {what})")
    return path


def require_subdirs(root: Path, names: tuple[str, ...], layout: str) -> tuple[Path, ...]:
    """``root/<name>`` for each of ``names``; a :class:`DatasetError` naming the first that is missing."""
    for name in names:
        if not (root / name).is_dir():
            raise DatasetError(f"{root}: expected a '{name}' directory ({layout})")
    return tuple(root / name for name in names)


def image_files(directory: Path) -> list[Path]:
    """The image files of ``directory`` (by suffix), in name order."""
    return [p for p in sorted(directory.iterdir()) if p.suffix.lower() in IMAGE_SUFFIXES]


def require_sources(sources: list[Source], where: Path, layout: str) -> list[Source]:
    """``sources``, or a :class:`DatasetError` saying ``where`` holds no images."""
    if not sources:
        raise DatasetError(f"{where}: no images found (expected {layout})")
    return sources


# -- decoding -------------------------------------------------------------------------------
def decode(kind: str, source: Source) -> Decoded:
    """The image, three-class mask and boxes of ``source``; raises :class:`UnreadableFileError` or
    :class:`DatasetError` (a label value outside the layout's known ids) naming the file."""
    if not source.label.is_file():
        what = {"umd": "label file", "iit_aff": "affordance label file"}.get(kind, "mask")
        raise UnreadableFileError(f"{source.label}: missing {what} for {source.image.name}")
    if kind == "umd":
        label = read_umd_label(source.label)
        image = read_rgb(source.image)
        check_same_size(image, label, source.image, source.label)
        if not np.array_equal(label, np.round(label)):
            raise DatasetError(f"{source.label}: '{UMD_LABEL_KEY}' must hold integer affordance ids")
        return Decoded(image, to_three_class(label.astype(np.int64), UMD.grasp_ids, UMD.known_ids, str(source.label)))
    if kind == "iit_aff":
        label = read_int_grid(source.label)
        image = read_rgb(source.image)
        check_same_size(image, label, source.image, source.label)
        mask = to_three_class(label, IIT_AFF.grasp_ids, IIT_AFF.known_ids, str(source.label))
        boxes = read_boxes(source.boxes) if source.boxes is not None and source.boxes.is_file() else None
        return Decoded(image, mask, boxes)
    label = read_label_png(source.label)
    image = read_rgb(source.image)
    check_same_size(image, label, source.image, source.label)
    return Decoded(image, check_three_class(label, str(source.label)))


def read_rgb(path: Path) -> np.ndarray:
    """An image file as ``HxWx3`` uint8 RGB."""
    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"))
    except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError) as exc:
        raise UnreadableFileError(f"{path}: cannot decode image ({exc})") from None


def read_label_png(path: Path) -> np.ndarray:
    """A single-channel (``L`` or palette ``P``) PNG mask as ``HxW`` uint8 ids."""
    try:
        with Image.open(path) as img:
            if img.mode not in ("L", "P", "I", "I;16"):
                raise DatasetError(f"{path}: expected a single-channel mask PNG of class ids (got mode {img.mode})")
            return np.asarray(img).astype(np.int64)
    except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError) as exc:
        if isinstance(exc, DatasetError):
            raise
        raise UnreadableFileError(f"{path}: cannot decode mask ({exc})") from None


def read_int_grid(path: Path) -> np.ndarray:
    """A text file of whitespace-separated integers, one image row per line, as ``HxW`` int64."""
    try:
        lines = [line.split() for line in path.read_text(encoding="ascii").splitlines() if line.strip()]
        if not lines or any(len(row) != len(lines[0]) for row in lines):
            raise ValueError("rows must all have the same number of integers")
        return np.array(lines, dtype=np.int64)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise UnreadableFileError(f"{path}: cannot read integer label grid ({exc})") from None


def read_umd_label(path: Path) -> np.ndarray:
    """The ``gt_label`` array of a UMD ``_label.mat`` file (2-D, numeric)."""
    try:
        data = scipy.io.loadmat(path, variable_names=[UMD_LABEL_KEY])
    except Exception as exc:  # scipy raises MatReadError, ValueError, OSError... on bad files
        raise UnreadableFileError(f"{path}: cannot read MATLAB file ({exc})") from None
    if UMD_LABEL_KEY not in data:
        raise UnreadableFileError(f"{path}: no '{UMD_LABEL_KEY}' variable")
    label = np.asarray(data[UMD_LABEL_KEY])
    if label.ndim != 2 or not np.issubdtype(label.dtype, np.number):
        raise UnreadableFileError(f"{path}: '{UMD_LABEL_KEY}' must be a 2-D numeric array (got {label.shape})")
    return label


def read_boxes(path: Path) -> list[Box]:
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


def check_same_size(image: np.ndarray, label: np.ndarray, image_path: Path, label_path: Path) -> None:
    if image.shape[:2] != label.shape:
        raise UnreadableFileError(
            f"{label_path}: label is {label.shape[1]}x{label.shape[0]} but {image_path.name} is "
            f"{image.shape[1]}x{image.shape[0]}"
        )


# -- classes and boxes ----------------------------------------------------------------------
def to_three_class(label: np.ndarray, grasp_ids: frozenset[int], known_ids: frozenset[int], where: str) -> np.ndarray:
    """Map a dataset's affordance ids to background (0), grasp (1), dont_grasp (2).

    0 stays background, ids in ``grasp_ids`` become grasp, every other id in ``known_ids``
    becomes dont_grasp; any other value is a :class:`DatasetError` naming ``where``.
    """
    values = np.unique(label)
    unknown = [int(v) for v in values if v != 0 and int(v) not in known_ids]
    if unknown:
        raise DatasetError(
            f"{where}: label ids {unknown} are outside the known ids 0 (background), {sorted(known_ids)}"
        )
    lut = np.zeros(max(known_ids) + 1, dtype=np.uint8)
    for i in known_ids:
        lut[i] = GRASP if i in grasp_ids else DONT_GRASP
    return lut[label.astype(np.int64)]


def check_three_class(mask: np.ndarray, where: str) -> np.ndarray:
    """A mask that is already in the three-class scheme: values must be 0, 1 or 2."""
    bad = [int(v) for v in np.unique(mask) if v not in (BACKGROUND, GRASP, DONT_GRASP)]
    if bad:
        raise DatasetError(f"{where}: mask values {bad} are outside 0 (background), 1 (grasp), 2 (dont_grasp)")
    return mask.astype(np.uint8)


def foreground_box(mask: np.ndarray) -> Box | None:
    """Inclusive ``(x1, y1, x2, y2)`` of the nonzero pixels, or ``None`` for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1])


def clip_box(box: Box, height: int, width: int) -> Box | None:
    """The box clipped to the image, or ``None`` when nothing of it is inside."""
    x1, y1, x2, y2 = box
    x1, y1 = max(x1, 0), max(y1, 0)
    x2, y2 = min(x2, width - 1), min(y2, height - 1)
    if x2 < x1 or y2 < y1:
        return None
    return x1, y1, x2, y2


def object_boxes(decoded: Decoded) -> list[Box]:
    """The crop box of every object of a decoded source (an empty mask, or a box outside the image: none)."""
    h, w = decoded.mask.shape
    if decoded.boxes is None:
        box = foreground_box(decoded.mask)
        return [] if box is None else [box]
    return [b for b in (clip_box(box, h, w) for box in decoded.boxes) if b is not None]
