"""Grasp descriptors of the paper (§IV.C), from class-id masks; errors between prediction and truth.

All lengths are shares of the mask side ``m`` (the image side at the network's output
resolution); angles are in degrees. For one image:

- barycenter error: ``|x_pred - x_true| / m`` and ``|y_pred - y_true| / m`` of the mean
  position of the grasp pixels (scored when both masks hold grasp pixels);
- width / height error: ``|W_pred - W_true| / m`` and likewise for H, where W and H are the
  extent (max - min + 1) of the object's non-background pixels;
- orientation error: the angle between the principal components of the true and the
  predicted grasp masks, modulo 180 (in [0, 90]), scored only for elongated true grasp
  masks (variance ratio >= :data:`worker.metrics.ELONGATION_MIN`).

:func:`grasp_descriptor_errors` averages each error over the images where it is defined
and reports its standard error and count, plus how many images had true grasp pixels
but none predicted (``grasp_missed``).
"""

from __future__ import annotations

import math

import numpy as np

from search_space.classes import GRASP
from worker.metrics import ELONGATION_MIN


def barycenter(mask: np.ndarray) -> tuple[float, float] | None:
    """Mean ``(x, y)`` of the pixels that are True, or ``None``."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return float(xs.mean()), float(ys.mean())


def extent(mask: np.ndarray) -> tuple[int, int] | None:
    """``(width, height)`` in pixels of the True pixels' bounding box, or ``None``."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)


def principal_axis(mask: np.ndarray) -> tuple[float, float] | None:
    """``(angle_degrees in [0, 180), variance ratio)`` of the True pixels' principal component, or ``None``.

    The angle is measured from the +x axis towards +y (image rows grow downwards).
    """
    ys, xs = np.nonzero(mask)
    if xs.size < 2:
        return None
    cov = np.cov(np.stack([xs, ys]).astype(np.float64))
    values, vectors = np.linalg.eigh(cov)
    vx, vy = vectors[:, 1]
    ratio = float(values[1] / values[0]) if values[0] > 1e-12 else math.inf
    return float(np.degrees(np.arctan2(vy, vx)) % 180.0), ratio


def angle_difference(a: float, b: float) -> float:
    """Smallest difference between two undirected angles in degrees, in [0, 90]."""
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d)


def image_errors(target: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """The descriptor errors of one image that are defined for it (missing keys are undefined)."""
    m = target.shape[0]
    out: dict[str, float] = {}
    true_grasp, pred_grasp = target == GRASP, pred == GRASP
    bt, bp = barycenter(true_grasp), barycenter(pred_grasp)
    if bt and bp:
        out["barycenter_x"] = abs(bp[0] - bt[0]) / m
        out["barycenter_y"] = abs(bp[1] - bt[1]) / m
    et, ep = extent(target != 0), extent(pred != 0)
    if et and ep:
        out["width"] = abs(ep[0] - et[0]) / m
        out["height"] = abs(ep[1] - et[1]) / m
    at, ap = principal_axis(true_grasp), principal_axis(pred_grasp)
    if at and ap and at[1] >= ELONGATION_MIN:
        out["orientation_degrees"] = angle_difference(at[0], ap[0])
    return out


DESCRIPTOR_KEYS: tuple[str, ...] = ("barycenter_x", "barycenter_y", "width", "height", "orientation_degrees")


def grasp_descriptor_errors(targets: np.ndarray, preds: np.ndarray) -> dict[str, object]:
    """Mean, standard error and count of every descriptor error over ``N x m x m`` masks."""
    per_key: dict[str, list[float]] = {k: [] for k in DESCRIPTOR_KEYS}
    missed = 0
    for t, p in zip(targets, preds, strict=True):
        if (t == GRASP).any() and not (p == GRASP).any():
            missed += 1
        for k, v in image_errors(t, p).items():
            per_key[k].append(v)
    out: dict[str, object] = {}
    for k, values in per_key.items():
        arr = np.asarray(values, dtype=np.float64)
        out[k] = {
            "mean": float(arr.mean()) if arr.size else None,
            "standard_error": float(arr.std(ddof=1) / math.sqrt(arr.size)) if arr.size > 1 else None,
            "count": int(arr.size),
        }
    out["grasp_missed"] = missed
    out["elongation_min"] = ELONGATION_MIN
    return out
