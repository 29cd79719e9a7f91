"""Checking a dataset tree before it enters the catalog: every file decoded, every problem named.

:func:`check_dataset` reads a UMD, IIT-AFF or ``folder`` tree with the rules the worker
trains with (:mod:`core.datasets.layouts`) but refuses what the worker would merely skip: an
image without its label, a label without its image, an unreadable file, a label value
outside the layout's ids, an image over :data:`MAX_IMAGE_PIXELS`, too few groups for
train, validation and test splits. It answers the dataset's counts (source images, and
object crops per split as the worker splits them with the default recipe) and its class
balance (share of mask pixels of each class, over every mask at full resolution).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError

from core.datasets.layouts import (
    CLASS_NAMES,
    DEFAULT_TEST_FRACTION,
    LAYOUTS,
    DatasetError,
    Source,
    UnreadableFileError,
    decode,
    label_files,
    list_sources,
    object_boxes,
    split_counts,
)
from core.recipe import DEFAULT_RECIPE

MAX_PROBLEMS = 16
"""A check stops after this many problems (and says so): enough to fix, without decoding a hopeless tree (and
within the 20 errors an API 422 lists)."""
MAX_IMAGE_PIXELS = 40_000_000
"""Larger images are refused before they are decoded (an RGB image of 40 MP takes 120 MB)."""
LABEL_BYTES_PER_PIXEL = {"umd": 16, "iit_aff": 8, "folder": 16}
"""A label file may be at most this many bytes per pixel of its image (and 64 KiB more): a MATLAB array of
float64, a text grid of one-digit ids with generous spacing, a 16-bit PNG."""
MAX_BOXES_BYTES = 1 << 20


@dataclass(frozen=True)
class DatasetStats:
    """``counts``: source ``images`` and object crops per split; ``class_balance``: pixel shares per class."""

    counts: dict[str, int]
    class_balance: dict[str, float]


class DatasetProblems(ValueError):
    """A tree that cannot enter the catalog; ``problems`` name each file and what is wrong with it."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("; ".join(problems))


def check_dataset(
    kind: str, root: Path, *, options: Mapping[str, Any] | None = None, names_from: Path | None = None,
    max_problems: int = MAX_PROBLEMS,
) -> DatasetStats:
    """The counts and class balance of the ``kind`` tree at ``root``, or :class:`DatasetProblems`.

    Paths in the problems are relative to ``names_from`` (e.g. an archive's root) when it
    is given. ``options`` are the dataset's loader options (``test_fraction``, ``test_seed``).
    """
    if kind not in LAYOUTS:
        raise DatasetProblems([f"kind: expected one of {', '.join(LAYOUTS)} (got {kind!r})"])
    problems = _Problems(max_problems, names_from)
    try:
        sources = list_sources(kind, root)
    except DatasetError as exc:
        problems.add(str(exc))
        raise DatasetProblems(problems.items) from None
    for label in _unpaired(kind, root, sources):
        problems.add(f"{label}: no image pairs with this label file (expected {LAYOUTS[kind].description})")
    objects: dict[str, int] = {}
    pixels = np.zeros(len(CLASS_NAMES), dtype=np.int64)
    for source in sources:
        if problems.full:
            problems.stop()
            break
        try:
            _check_sizes(kind, source)
            decoded = decode(kind, source)
        except (DatasetError, UnreadableFileError) as exc:
            problems.add(str(exc))
            continue
        objects[source.group] = objects.get(source.group, 0) + len(object_boxes(decoded))
        pixels += np.bincount(decoded.mask.ravel(), minlength=len(CLASS_NAMES))[: len(CLASS_NAMES)]
    if problems.items:
        raise DatasetProblems(problems.items)
    counts = {"images": len(sources), **_splits(objects, options or {}, root, problems)}
    if problems.items:
        raise DatasetProblems(problems.items)
    total = int(pixels.sum()) or 1
    return DatasetStats(counts, {name: round(int(n) / total, 6) for name, n in zip(CLASS_NAMES, pixels, strict=True)})


class _Problems:
    def __init__(self, limit: int, names_from: Path | None) -> None:
        self.items: list[str] = []
        self.limit = limit
        self.prefix = f"{names_from}/" if names_from is not None else None

    @property
    def full(self) -> bool:
        return len(self.items) >= self.limit

    def add(self, message: str) -> None:
        if self.prefix is not None:
            message = message.replace(self.prefix, "").replace(self.prefix.rstrip("/"), "the archive's top level")
        if self.full:
            self.stop()
        else:
            self.items.append(message)

    def stop(self) -> None:
        """Says, once, that the check stopped at the limit."""
        if len(self.items) == self.limit:
            self.items.append(f"the check stopped after {self.limit} problems; there may be more")


def _unpaired(kind: str, root: Path, sources: list[Source]) -> Iterator[Path]:
    """Label (and box) files that no source image pairs with."""
    paired = {s.label for s in sources} | {s.boxes for s in sources if s.boxes is not None}
    return (path for path in label_files(kind, root) if path not in paired)


def _check_sizes(kind: str, source: Source) -> None:
    """Refuses, from the image's header and the files' sizes, what would take too much memory to decode.

    An image over :data:`MAX_IMAGE_PIXELS`, or a label file far larger than a label of that
    image can be (:data:`LABEL_BYTES_PER_PIXEL`), or an IIT-AFF box file over
    :data:`MAX_BOXES_BYTES`. An image whose header cannot be read is refused as undecodable.
    """
    try:
        with Image.open(source.image) as img:
            width, height = img.size
    except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError) as exc:
        raise UnreadableFileError(f"{source.image}: cannot decode image ({exc})") from None
    if width * height > MAX_IMAGE_PIXELS:
        raise UnreadableFileError(f"{source.image}: {width}x{height} pixels is over the {MAX_IMAGE_PIXELS} "
                                  "this server decodes")
    per_pixel = LABEL_BYTES_PER_PIXEL[kind]
    if source.label.is_file() and source.label.stat().st_size > per_pixel * width * height + 65536:
        raise UnreadableFileError(f"{source.label}: {source.label.stat().st_size} bytes is far more than a label of "
                                  f"the {width}x{height} image {source.image.name} takes")
    if source.boxes is not None and source.boxes.is_file() and source.boxes.stat().st_size > MAX_BOXES_BYTES:
        raise UnreadableFileError(f"{source.boxes}: over {MAX_BOXES_BYTES} bytes of object boxes")


def _splits(objects: dict[str, int], options: Mapping[str, Any], root: Path, problems: _Problems) -> dict[str, int]:
    test_fraction = options.get("test_fraction", DEFAULT_TEST_FRACTION)
    test_seed = options.get("test_seed", 0)
    if isinstance(test_fraction, bool) or not isinstance(test_fraction, (int, float)) or not 0 < test_fraction < 1:
        problems.add(f"option test_fraction: expected a fraction strictly between 0 and 1 (got {test_fraction!r})")
        return {}
    if isinstance(test_seed, bool) or not isinstance(test_seed, int):
        problems.add(f"option test_seed: expected an integer (got {test_seed!r})")
        return {}
    if len(objects) < 3:
        problems.add(f"{root}: {len(objects)} group(s) of images; at least 3 are needed for train, validation and "
                     "test splits (expected more images or object instances)")
        return {}
    counts = split_counts(objects, float(test_fraction), test_seed, DEFAULT_RECIPE.val_fraction, DEFAULT_RECIPE.seed)
    for split in ("train", "val", "test"):
        if counts[split] == 0:
            problems.add(f"{root}: the {split} split would hold no object crop (expected labelled objects in more "
                         "images or object instances)")
    return counts
