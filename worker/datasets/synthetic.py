"""The built-in ``synthetic`` dataset: seeded procedural tools on textured backgrounds.

Every image holds one tool made of a *handle* (grasp) and a *functional part*
(dont_grasp): a knife blade, a spoon bowl on a neck, a hammer head, a turner plate, or a
mug body with a ring handle. Colours and textures are drawn independently of the class
(the handle and the part share one colour a third of the time), so only shape and layout
tell the classes apart. Pose (rotation over the full circle, position), scale and
proportions, background texture, background-class distractor blobs, lighting and sensor
noise are random. Masks are exact: image and mask are painted from the same pixel sets.

Item ``i`` is drawn from ``numpy.random.default_rng((seed, i))``, so the dataset is a
pure function of ``(n_images, seed, canvas)``. Options (``spec.options``): ``n_images``
(default 3000), ``seed`` (default 0), ``canvas`` (side of the generated image, default 96).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from core.datasets.catalog import SYNTHETIC_GENERATOR_VERSION
from worker.datasets.base import DONT_GRASP, GRASP, DatasetError, Item, RawObject

GENERATOR_VERSION = SYNTHETIC_GENERATOR_VERSION
"""Part of the cache fingerprint and of the dataset's snapshot: bump it (in ``core.datasets.catalog``) whenever the
generated images change."""
DEFAULT_N_IMAGES = 3000
DEFAULT_CANVAS = 96
TOOL_KINDS: tuple[str, ...] = ("knife", "spoon", "hammer", "turner", "mug")


def _option_int(options: Mapping[str, Any], name: str, default: int, low: int, high: int) -> int:
    value = options.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise DatasetError(f"synthetic dataset option {name}: expected an integer in [{low}, {high}] (got {value!r})")
    return value


def list_items(options: Mapping[str, Any]) -> list[Item]:
    """One item per generated image; each is its own split group."""
    n_images = _option_int(options, "n_images", DEFAULT_N_IMAGES, 10, 1_000_000)
    seed = _option_int(options, "seed", 0, 0, 2**31 - 1)
    canvas = _option_int(options, "canvas", DEFAULT_CANVAS, 32, 1024)
    return [
        Item(key=f"synthetic[{i}]", group=f"{i}", load=partial(_load_one, seed, i, canvas)) for i in range(n_images)
    ]


def _load_one(seed: int, index: int, canvas: int) -> list[RawObject]:
    image, mask = generate_image(np.random.default_rng((seed, index)), canvas)
    return [RawObject(image=image, mask=mask)]


def generate_image(rng: np.random.Generator, canvas: int) -> tuple[np.ndarray, np.ndarray]:
    """One ``canvasxcanvas`` RGB uint8 image and its exact three-class mask."""
    y, x = np.mgrid[0:canvas, 0:canvas].astype(np.float32) + 0.5
    image = _background(rng, x, y, canvas)
    _paint_distractors(rng, image, x, y, canvas)
    handle, part = _tool_shape(rng, x, y, canvas)
    handle_colour = rng.uniform(20, 235, size=3)
    part_colour = handle_colour if rng.random() < 1 / 3 else rng.uniform(20, 235, size=3)
    image[part] = _texture(rng, part_colour, x[part], y[part], canvas)
    image[handle] = _texture(rng, handle_colour, x[handle], y[handle], canvas)
    mask = np.zeros((canvas, canvas), dtype=np.uint8)
    mask[part] = DONT_GRASP
    mask[handle] = GRASP
    image = _lighting_and_noise(rng, image, x, y, canvas)
    return image, mask


def _background(rng: np.random.Generator, x: np.ndarray, y: np.ndarray, canvas: int) -> np.ndarray:
    base = rng.uniform(0, 255, size=3).astype(np.float32)
    image = np.broadcast_to(base, (canvas, canvas, 3)).copy()
    for _ in range(int(rng.integers(1, 4))):
        freq = rng.uniform(0.5, 8.0) * 2 * np.pi / canvas
        angle = rng.uniform(0, np.pi)
        wave = np.sin(freq * (x * np.cos(angle) + y * np.sin(angle)) + rng.uniform(0, 2 * np.pi))
        if rng.random() < 0.4:
            wave = np.sign(wave)
        image += wave[..., None] * rng.uniform(-60, 60, size=3).astype(np.float32)
    return image


def _paint_distractors(rng: np.random.Generator, image: np.ndarray, x: np.ndarray, y: np.ndarray, canvas: int) -> None:
    """Background-class blobs: ellipses and bars of any colour, so colour edges alone are not the object."""
    for _ in range(int(rng.poisson(1.2))):
        cx, cy = rng.uniform(0, canvas, size=2)
        a, b = rng.uniform(0.03, 0.15, size=2) * canvas
        angle = rng.uniform(0, np.pi)
        u, v = _rotate(x - cx, y - cy, angle)
        ellipse = rng.random() < 0.5
        region = ((u / a) ** 2 + (v / b) ** 2 <= 1) if ellipse else ((np.abs(u) <= a) & (np.abs(v) <= b / 3))
        image[region] = rng.uniform(0, 255, size=3)


def _rotate(dx: np.ndarray, dy: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.cos(angle), np.sin(angle)
    return dx * c + dy * s, -dx * s + dy * c


def _tool_shape(
    rng: np.random.Generator, x: np.ndarray, y: np.ndarray, canvas: int
) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (handle, part) pixel sets of one tool in a random pose."""
    kind = TOOL_KINDS[int(rng.integers(len(TOOL_KINDS)))]
    length = rng.uniform(0.55, 0.9) * canvas
    cx, cy = canvas / 2 + rng.uniform(-0.08, 0.08, size=2) * canvas
    u, v = _rotate(x - cx, y - cy, rng.uniform(0, 2 * np.pi))
    if kind == "mug":
        return _mug(rng, u, v, length)
    u = u + length / 2  # the handle starts at u = 0, the tool ends at u = length
    handle_len = rng.uniform(0.35, 0.6) * length
    handle_half = rng.uniform(0.04, 0.08) * canvas
    taper = rng.uniform(0.7, 1.15)
    t = np.clip(u / handle_len, 0, 1)
    half = handle_half * (taper + (1 - taper) * t)
    handle = (u >= 0) & (u <= handle_len) & (np.abs(v) <= half)
    handle |= (u < 0) & (u**2 + v**2 <= handle_half**2 * taper**2)  # rounded butt
    part_len = length - handle_len
    w = u - handle_len
    inside = (w > 0) & (w <= part_len)
    if kind == "knife":
        width = rng.uniform(3.2, 5.0) * handle_half
        side = 1.0 if rng.random() < 0.5 else -1.0
        s = np.clip(w / part_len, 0, 1)
        vv = v * side
        part = inside & (vv <= handle_half * 0.8) & (vv >= handle_half * 0.8 - width * (1 - s**2))
    elif kind == "spoon":
        neck = rng.uniform(0.0, 0.15) * part_len
        ra, rb = (part_len - neck) / 2, rng.uniform(1.8, 3.0) * handle_half
        bowl = ((w - neck - ra) / ra) ** 2 + (v / rb) ** 2 <= 1
        part = (inside & (w <= neck + ra) & (np.abs(v) <= handle_half * 0.7)) | bowl
    elif kind == "hammer":
        head_len = rng.uniform(0.25, 0.5) * part_len  # the head sits right at the end of the handle
        head_half = rng.uniform(2.0, 4.0) * handle_half
        offset = rng.uniform(-0.4, 0.4) * head_half
        part = inside & (w <= head_len) & (np.abs(v - offset) <= head_half)
    else:  # turner: a short neck and a wide flat plate with rounded corners
        neck = rng.uniform(0.0, 0.15) * part_len
        plate_half = rng.uniform(1.8, 3.0) * handle_half
        corner = plate_half * 0.4
        plate = inside & (w > neck) & (np.abs(v) <= plate_half)
        far, side = w - (part_len - corner), np.abs(v) - (plate_half - corner)
        plate &= ~((far > 0) & (side > 0) & (far**2 + side**2 > corner**2))
        part = (inside & (w <= neck) & (np.abs(v) <= handle_half * 0.5)) | plate
    return handle, part & ~handle


def _mug(rng: np.random.Generator, u: np.ndarray, v: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A mug seen from the side: a (slightly tapered) body and a ring handle on one side."""
    body_half_u = rng.uniform(0.22, 0.32) * length
    body_half_v = rng.uniform(0.28, 0.4) * length
    taper = rng.uniform(0.8, 1.0)
    t = (v / body_half_v + 1) / 2
    half_u = body_half_u * (taper + (1 - taper) * t)
    body = (np.abs(u) <= half_u) & (np.abs(v) <= body_half_v)
    r_out = rng.uniform(0.45, 0.7) * body_half_v
    r_in = r_out * rng.uniform(0.45, 0.7)
    r = np.hypot(u - body_half_u, v - rng.uniform(-0.2, 0.2) * body_half_v)
    handle = (r <= r_out) & (r >= r_in) & (u > body_half_u * 0.9) & ~body
    return handle, body


def _texture(rng: np.random.Generator, colour: np.ndarray, x: np.ndarray, y: np.ndarray, canvas: int) -> np.ndarray:
    """Colours of a part's pixels: flat, striped or speckled, independent of the class."""
    style = int(rng.integers(3))
    if style == 0:
        pattern = np.zeros_like(x)
    elif style == 1:
        freq = rng.uniform(2, 10) * 2 * np.pi / canvas
        angle = rng.uniform(0, np.pi)
        pattern = np.sin(freq * (x * np.cos(angle) + y * np.sin(angle)))
    else:
        pattern = rng.uniform(-1, 1, size=x.shape).astype(np.float32)
    amplitude = rng.uniform(0, 40)
    return np.asarray(colour, dtype=np.float32) + amplitude * pattern[:, None]


def _lighting_and_noise(
    rng: np.random.Generator, image: np.ndarray, x: np.ndarray, y: np.ndarray, canvas: int
) -> np.ndarray:
    gain = rng.uniform(0.6, 1.3)
    gx, gy = rng.uniform(-0.4, 0.4, size=2) / canvas
    light = gain * (1 + gx * (x - canvas / 2) + gy * (y - canvas / 2))
    image = image * light[..., None] + rng.uniform(-30, 30)
    image += rng.normal(0, rng.uniform(2, 12), size=image.shape).astype(np.float32)
    return np.clip(image, 0, 255).astype(np.uint8)
