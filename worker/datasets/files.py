"""Decoding source files; every decode failure is an :class:`UnreadableFileError` naming the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from worker.datasets.base import DatasetError, Item, UnreadableFileError


def read_rgb(path: Path) -> np.ndarray:
    """An image file as ``HxWx3`` uint8 RGB."""
    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"))
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise UnreadableFileError(f"{path}: cannot decode image ({exc})") from None


def read_label_png(path: Path) -> np.ndarray:
    """A single-channel (``L`` or palette ``P``) PNG mask as ``HxW`` uint8 ids."""
    try:
        with Image.open(path) as img:
            if img.mode not in ("L", "P", "I", "I;16"):
                raise DatasetError(f"{path}: expected a single-channel mask PNG of class ids (got mode {img.mode})")
            return np.asarray(img).astype(np.int64)
    except (OSError, UnidentifiedImageError, ValueError) as exc:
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


def check_same_size(image: np.ndarray, label: np.ndarray, image_path: Path, label_path: Path) -> None:
    if image.shape[:2] != label.shape:
        raise UnreadableFileError(
            f"{label_path}: label is {label.shape[1]}x{label.shape[0]} but {image_path.name} is "
            f"{image.shape[1]}x{image.shape[0]}"
        )


def require_dir(path: Path | None, what: str) -> Path:
    if path is None:
        raise DatasetError(f"{what}: the dataset has no path (expected the directory of its files)")
    if not path.is_dir():
        raise DatasetError(f"{path}: no such directory (expected {what})")
    return path


# -- layouts ----------------------------------------------------------------------------------
IMAGE_SUFFIXES: tuple[str, ...] = (".png", ".jpg", ".jpeg")


def require_subdirs(root: Path, names: tuple[str, ...], layout: str) -> tuple[Path, ...]:
    """``root/<name>`` for each of ``names``; a :class:`DatasetError` naming the first that is missing."""
    for name in names:
        if not (root / name).is_dir():
            raise DatasetError(f"{root}: expected a '{name}' directory ({layout})")
    return tuple(root / name for name in names)


def image_files(directory: Path) -> list[Path]:
    """The image files of ``directory`` (by suffix), in name order."""
    return [p for p in sorted(directory.iterdir()) if p.suffix.lower() in IMAGE_SUFFIXES]


def require_items(items: list[Item], where: Path, layout: str) -> list[Item]:
    """``items``, or a :class:`DatasetError` saying ``where`` holds no images."""
    if not items:
        raise DatasetError(f"{where}: no images found (expected {layout})")
    return items


def require_label(label_path: Path, image_path: Path, what: str) -> None:
    """An :class:`UnreadableFileError` when the label file of ``image_path`` is missing."""
    if not label_path.is_file():
        raise UnreadableFileError(f"{label_path}: missing {what} for {image_path.name}")
