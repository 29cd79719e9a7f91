"""Small datasets written to disk in the exact published layouts (UMD, IIT-AFF, folder)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import scipy.io
from PIL import Image

TINY_GENOME = {
    "input_size": 32,
    "head_filters": 8,
    "blocks": [
        {"expand_filters": 16, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 16},
        {"expand_filters": 32, "kernel_size": 3, "stride": 1, "activation": "hard_swish", "filters": 16},
        {"expand_filters": 32, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 24},
    ],
}


def tool_label(height: int, width: int, grasp_id: int, part_id: int, seed: int) -> np.ndarray:
    """A label image with a horizontal tool: handle (``grasp_id``) on the left, part (``part_id``) on the right."""
    rng = np.random.default_rng(seed)
    label = np.zeros((height, width), dtype=np.uint8)
    top = int(rng.integers(2, height // 2))
    left = int(rng.integers(1, width // 4))
    label[top : top + 4, left : left + width // 3] = grasp_id
    label[top - 2 : top + 6, left + width // 3 : left + 2 * width // 3] = part_id
    return label


def random_rgb(height: int, width: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, size=(height, width, 3), dtype=np.uint8)


def write_umd(root: Path, instances: tuple[str, ...] = ("knife_01", "knife_02", "mug_01", "spoon_01"),
              views: int = 3, height: int = 30, width: int = 40) -> Path:
    """``root/tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg`` + ``..._label.mat`` (key ``gt_label``)."""
    for i, inst in enumerate(instances):
        d = root / "tools" / inst
        d.mkdir(parents=True, exist_ok=True)
        for v in range(1, views + 1):
            seed = 100 * i + v
            grasp_id, part_id = (7, 4) if inst.startswith("mug") else (1, 2)
            Image.fromarray(random_rgb(height, width, seed)).save(d / f"{inst}_{v:08d}_rgb.jpg", quality=95)
            scipy.io.savemat(d / f"{inst}_{v:08d}_label.mat",
                             {"gt_label": tool_label(height, width, grasp_id, part_id, seed)})
    return root


def write_iit(root: Path, stems: tuple[str, ...] = ("0", "1", "2", "3", "4"), height: int = 30, width: int = 60,
              boxes: bool = True) -> Path:
    """``rgb/<stem>.jpg``, ``affordances_labels/<stem>.txt`` (int grid), ``object_labels/<stem>.txt`` boxes.

    Each image holds two objects side by side: a (5 grasp, 2 cut) tool on the left and a
    (9 w-grasp, 1 contain) one on the right.
    """
    for sub in ("rgb", "affordances_labels", "object_labels"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for i, stem in enumerate(stems):
        half = width // 2
        left = tool_label(height, half, 5, 2, i)
        right = tool_label(height, half, 9, 1, 50 + i)
        label = np.concatenate([left, right], axis=1)
        Image.fromarray(random_rgb(height, width, i)).save(root / "rgb" / f"{stem}.jpg", quality=95)
        (root / "affordances_labels" / f"{stem}.txt").write_text(
            "\n".join(" ".join(str(v) for v in row) for row in label) + "\n"
        )
        if boxes:
            (root / "object_labels" / f"{stem}.txt").write_text(f"3 0 0 {half - 1} {height - 1}\n"
                                                                f"7 {half} 0 {width - 1} {height - 1}\n")
    return root


def write_folder(root: Path, n: int = 6, height: int = 24, width: int = 32) -> Path:
    """``images/<stem>.png`` + ``masks/<stem>.png`` with 0 background, 1 grasp, 2 dont_grasp."""
    (root / "images").mkdir(parents=True, exist_ok=True)
    (root / "masks").mkdir(parents=True, exist_ok=True)
    for i in range(n):
        Image.fromarray(random_rgb(height, width, i)).save(root / "images" / f"img{i}.png")
        Image.fromarray(tool_label(height, width, 1, 2, i)).save(root / "masks" / f"img{i}.png")
    return root


def write_genome(path: Path, genome: dict | None = None) -> Path:
    path.write_text(json.dumps(genome or TINY_GENOME))
    return path
