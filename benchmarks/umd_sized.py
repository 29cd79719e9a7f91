"""Write a UMD-layout dataset of the real size: synthetic RGB-D frames of UMD's tools, in UMD's published layout.

What it writes, under ``ROOT``::

    ROOT/tools/<obj>_<nn>/<obj>_<nn>_<idx>_rgb.jpg     640 x 480 RGB JPEG
    ROOT/tools/<obj>_<nn>/<obj>_<nn>_<idx>_depth.png   640 x 480 16-bit depth, millimetres
    ROOT/tools/<obj>_<nn>/<obj>_<nn>_<idx>_label.mat   key ``gt_label``, 480 x 640 uint8 UMD affordance ids
    ROOT/umd-sized.json                                the settings (a rerun with other settings is refused)

``--frames`` frames (default 10,000) are spread round-robin over ``--instances`` object instances
(default: all :data:`INSTANCES`, 105 instances of UMD's 17 tool categories; the per-category counts are
ours, in UMD's spirit, not its exact ones). Each frame draws its instance's tool (a handle and a
functional part, shaped and coloured per instance) at a random pose on a textured table; the label marks
exactly the drawn pixels with the part's UMD affordance id (1 grasp, 2 cut, 3 scoop, 4 contain, 5 pound,
6 support, 7 wrap-grasp) and the depth image puts the object nearer than the table. Content is a
deterministic function of ``--seed`` and the frame's instance and index, so a frame is the same whichever
process writes it. Frames are written by ``--processes`` processes; every file is written under a hidden
temporary name and renamed, so a frame whose three files exist is complete and a rerun skips it (resumable).
Prints, as one JSON object, the frames written and skipped, the size on disk and the time taken, with the
command line, commit and machine (:func:`benchmarks.records.provenance`).

    .venv/bin/python -m benchmarks.umd_sized ROOT [--frames 10000] [--processes 2] [--seed 0]
                                                  [--width 640] [--height 480] [--instances 105]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
import scipy.io
from PIL import Image, ImageDraw

from benchmarks.records import provenance

MANIFEST = "umd-sized.json"
GENERATOR_VERSION = 1
GRASP, CUT, SCOOP, CONTAIN, POUND, SUPPORT, WRAP_GRASP = 1, 2, 3, 4, 5, 6, 7
CATEGORIES: dict[str, tuple[int, int, int]] = {
    # category: (instances, the handle's affordance id, the functional part's affordance id)
    "bowl": (7, WRAP_GRASP, CONTAIN), "cup": (6, WRAP_GRASP, CONTAIN), "hammer": (4, GRASP, POUND),
    "knife": (12, GRASP, CUT), "ladle": (3, GRASP, CONTAIN), "mallet": (4, GRASP, POUND),
    "mug": (20, WRAP_GRASP, CONTAIN), "pot": (2, WRAP_GRASP, CONTAIN), "saw": (3, GRASP, CUT),
    "scissors": (8, GRASP, CUT), "scoop": (2, GRASP, SCOOP), "shears": (2, GRASP, CUT),
    "shovel": (2, GRASP, SCOOP), "spoon": (10, GRASP, SCOOP), "tenderizer": (2, GRASP, POUND),
    "trowel": (3, GRASP, SCOOP), "turner": (15, GRASP, SUPPORT),
}
ROUND_PARTS = frozenset({"bowl", "cup", "mug", "pot", "ladle", "spoon", "scoop"})
"""Categories whose functional part is drawn as an ellipse (the others as a rectangle)."""


def _instances() -> tuple[str, ...]:
    """Every instance, interleaved across categories (``bowl_01, cup_01, …, bowl_02, …``) so a prefix spans many."""
    names: list[str] = []
    for n in range(1, max(c[0] for c in CATEGORIES.values()) + 1):
        names.extend(f"{cat}_{n:02d}" for cat, (count, _, _) in CATEGORIES.items() if n <= count)
    return tuple(names)


INSTANCES: tuple[str, ...] = _instances()


@dataclass(frozen=True)
class Settings:
    frames: int
    width: int
    height: int
    seed: int
    instances: int

    def to_dict(self) -> dict[str, int]:
        return {"version": GENERATOR_VERSION, "frames": self.frames, "width": self.width, "height": self.height,
                "seed": self.seed, "instances": self.instances}


def frame_of(settings: Settings, frame: int) -> tuple[str, int]:
    """(instance, 1-based view index) of frame number ``frame``: round-robin over the instances."""
    return INSTANCES[frame % settings.instances], frame // settings.instances + 1


def frame_paths(root: Path, instance: str, idx: int) -> dict[str, Path]:
    stem = root / "tools" / instance / f"{instance}_{idx:08d}"
    return {kind: stem.with_name(f"{stem.name}_{kind}.{ext}")
            for kind, ext in (("depth", "png"), ("label", "mat"), ("rgb", "jpg"))}


def _polygon(cx: float, cy: float, across: float, angle: float, start: float, end: float) -> list[tuple[float, float]]:
    """The corners of a rectangle from ``start`` to ``end`` along a direction at ``angle``, ``across`` wide."""
    ux, uy, vx, vy = math.cos(angle), math.sin(angle), -math.sin(angle), math.cos(angle)
    return [(cx + ux * a + vx * b, cy + uy * a + vy * b)
            for a, b in ((start, -across / 2), (end, -across / 2), (end, across / 2), (start, across / 2))]


def _ellipse(cx: float, cy: float, across: float, angle: float, start: float, end: float) -> list[tuple[float, float]]:
    """A 48-gon of the ellipse inscribed in :func:`_polygon`'s rectangle (rotated with it)."""
    mid, ra, rb = (start + end) / 2, (end - start) / 2, across / 2
    ux, uy, vx, vy = math.cos(angle), math.sin(angle), -math.sin(angle), math.cos(angle)
    points = ((mid + ra * math.cos(t), rb * math.sin(t)) for t in np.linspace(0, 2 * math.pi, 48, endpoint=False))
    return [(cx + ux * a + vx * b, cy + uy * a + vy * b) for a, b in points]


def draw_frame(settings: Settings, instance: str, idx: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(RGB ``HxWx3`` uint8, depth ``HxW`` uint16 mm, label ``HxW`` uint8 UMD ids) of one frame."""
    category = instance.rsplit("_", 1)[0]
    _, handle_id, part_id = CATEGORIES[category]
    shape_rng = np.random.default_rng([settings.seed, INSTANCES.index(instance)])
    rng = np.random.default_rng([settings.seed, INSTANCES.index(instance), idx])
    w, h = settings.width, settings.height
    scale = min(w, h) / 480
    handle_len, handle_w = shape_rng.uniform(90, 160) * scale, shape_rng.uniform(18, 34) * scale
    part_len, part_w = shape_rng.uniform(70, 150) * scale, shape_rng.uniform(40, 110) * scale
    handle_rgb = tuple(int(v) for v in shape_rng.integers(20, 235, 3))
    part_rgb = tuple(int(v) for v in shape_rng.integers(20, 235, 3))
    angle = rng.uniform(0, 2 * math.pi)
    zoom = rng.uniform(0.8, 1.2)
    reach = (handle_len + part_len) * zoom / 2
    cx = rng.uniform(min(reach, w / 2), max(w - reach, w / 2))
    cy = rng.uniform(min(reach, h / 2), max(h - reach, h / 2))
    handle = _polygon(cx, cy, handle_w * zoom, angle, -reach, -reach + handle_len * zoom)
    part_start, part_end = -reach + handle_len * zoom, reach
    label_img = Image.new("L", (w, h), 0)
    ldraw = ImageDraw.Draw(label_img)
    ldraw.polygon(handle, fill=handle_id)
    if category in ROUND_PARTS:
        ldraw.polygon(_ellipse(cx, cy, part_w * zoom, angle, part_start, part_end), fill=part_id)
    else:
        ldraw.polygon(_polygon(cx, cy, part_w * zoom, angle, part_start, part_end), fill=part_id)
    label = np.asarray(label_img)
    table = np.array([150, 120, 90], dtype=np.float32) + rng.normal(0, 12, (1, 1, 3)).astype(np.float32)
    shade = np.linspace(0.85, 1.1, h, dtype=np.float32)[:, None, None]
    rgb = table * shade + rng.normal(0, 6, (h, w, 3)).astype(np.float32)
    for value, colour in ((handle_id, handle_rgb), (part_id, part_rgb)):
        rgb[label == value] = np.asarray(colour, dtype=np.float32) + rng.normal(0, 4, (int((label == value).sum()), 3))
    table_mm = 900 + np.linspace(-60, 60, h, dtype=np.float32)[:, None] + rng.normal(0, 3, (h, w))
    depth = table_mm - np.where(label > 0, 40.0 + 10 * (label == part_id), 0.0)
    return (np.clip(rgb, 0, 255).astype(np.uint8), np.clip(depth, 0, 65535).astype(np.uint16), label)


def frame_done(paths: dict[str, Path]) -> bool:
    return all(p.is_file() for p in paths.values())


def _write(path: Path, save: Callable[[BinaryIO], None]) -> None:
    """``save`` into a hidden temporary file beside ``path``, then rename it: ``path`` exists only when complete."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        save(f)
    os.replace(tmp, path)


def write_frame(root: Path, settings: Settings, frame: int) -> bool:
    """Write frame number ``frame`` unless its three files exist; True when it was written."""
    instance, idx = frame_of(settings, frame)
    paths = frame_paths(root, instance, idx)
    if frame_done(paths):
        return False
    rgb, depth, label = draw_frame(settings, instance, idx)
    _write(paths["depth"], lambda f: Image.fromarray(depth).save(f, format="PNG", compress_level=1))
    _write(paths["label"], lambda f: scipy.io.savemat(f, {"gt_label": label}, do_compression=True))
    _write(paths["rgb"], lambda f: Image.fromarray(rgb).save(f, format="JPEG", quality=90))
    return True


def _write_chunk(args: tuple[str, Settings, int, int]) -> int:
    root, settings, start, stop = args
    return sum(write_frame(Path(root), settings, f) for f in range(start, stop))


def prepare(root: Path, settings: Settings) -> None:
    """Create the instance directories and the manifest; refuse a root written with other settings."""
    manifest = root / MANIFEST
    if manifest.is_file():
        earlier = json.loads(manifest.read_text(encoding="utf-8"))
        if earlier != settings.to_dict():
            raise SystemExit(f"{root}: written with other settings {earlier} (asked for {settings.to_dict()}); "
                             "use another directory")
    for instance in INSTANCES[: settings.instances]:
        directory = root / "tools" / instance
        directory.mkdir(parents=True, exist_ok=True)
        for stale in directory.glob(".*.tmp-*"):
            stale.unlink()
    manifest.write_text(json.dumps(settings.to_dict()) + "\n", encoding="utf-8")


def generate(root: Path, settings: Settings, processes: int, chunk: int = 50) -> int:
    """Write every missing frame with ``processes`` processes; returns how many were written."""
    prepare(root, settings)
    chunks = [(str(root), settings, s, min(s + chunk, settings.frames)) for s in range(0, settings.frames, chunk)]
    if processes == 1:
        return sum(map(_write_chunk, chunks))
    with ProcessPoolExecutor(processes) as pool:
        return sum(pool.map(_write_chunk, chunks))


def disk_bytes(root: Path) -> int:
    """Bytes the files under ``root`` occupy on disk (allocated blocks)."""
    return sum(p.stat().st_blocks * 512 for p in root.rglob("*") if p.is_file())


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1 (got {value})")
    return value


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("root", type=Path, help="the dataset's root directory (created)")
    p.add_argument("--frames", type=_positive, default=10_000)
    p.add_argument("--processes", type=_positive, default=os.cpu_count() or 1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--width", type=_positive, default=640)
    p.add_argument("--height", type=_positive, default=480)
    p.add_argument("--instances", type=_positive, default=len(INSTANCES),
                   help=f"object instances to spread the frames over (at most {len(INSTANCES)})")
    args = p.parse_args(argv)
    if args.instances > len(INSTANCES) or args.instances < 3:
        p.error(f"--instances: expected 3 to {len(INSTANCES)} (got {args.instances})")
    if args.width < 32 or args.height < 32:
        p.error("--width, --height: at least 32 pixels")
    settings = Settings(args.frames, args.width, args.height, args.seed, args.instances)
    start = time.perf_counter()
    written = generate(args.root, settings, args.processes)
    seconds = time.perf_counter() - start
    size = disk_bytes(args.root)
    print(json.dumps({**provenance("umd_sized", ["python", "-m", "benchmarks.umd_sized"]),
                      "root": str(args.root), "frames": settings.frames, "written": written,
                      "skipped_complete": settings.frames - written, "instances": settings.instances,
                      "processes": args.processes, "seconds": round(seconds, 1), "disk_bytes": size,
                      "disk_gib": round(size / 2**30, 3), "load_average": list(os.getloadavg())}))
    print(f"{written} frames written, {settings.frames - written} already complete, {size / 2**30:.2f} GiB on disk "
          f"in {seconds:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
