"""Segmentation metrics and grasp descriptors on class-id masks (numpy and scipy, no torch).

- Per-class pixel accuracy (the paper's Table I): correct pixels of a class over
  that class's ground-truth pixels, pooled over a split; ``mean`` averages the classes.
- IoU per class pooled over a split; mIoU is their mean.
- The weighted F-measure F^w_beta of Margolin, Zelnik-Manor and Tal (CVPR 2014), per class
  on that class's binary map, with beta^2 = 1 (as seeds 001 and 003 report it); averaged
  over the images whose ground truth holds the class.
- Grasp descriptors (the paper, §IV.C): barycenter of the grasp pixels, the object's
  width and height (extent of its non-background pixels), and the orientation of the
  grasp mask's principal component, compared between prediction and ground truth.

A class absent from the ground truth has an undefined score (``nan``); means skip it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from search_space.classes import CLASS_NAMES, MEAN, NUM_CLASSES

BETA2 = 1.0
"""beta^2 of F^w_beta; 1 weighs weighted precision and recall equally (Margolin et al.'s default)."""
ELONGATION_MIN = 4.0
"""Orientation is scored only when the true grasp mask's principal variances differ by this
ratio (its length is at least about twice its width); it is undefined for round masks."""


def confusion_matrix(target: np.ndarray, pred: np.ndarray, num_classes: int = NUM_CLASSES) -> np.ndarray:
    """``num_classes x num_classes`` int64 counts, rows = true class, columns = predicted class."""
    idx = target.astype(np.int64).ravel() * num_classes + pred.astype(np.int64).ravel()
    return np.bincount(idx, minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def _nanmean(values: Sequence[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(sum(finite) / len(finite)) if finite else math.nan


def per_class_accuracy(confusion: np.ndarray) -> dict[str, float]:
    """Recall of each class (correct / true pixels of the class) and their ``mean``."""
    true = confusion.sum(axis=1)
    acc = {
        name: float(confusion[i, i] / true[i]) if true[i] else math.nan for i, name in enumerate(CLASS_NAMES)
    }
    acc[MEAN] = _nanmean(list(acc.values()))
    return acc


def per_class_iou(confusion: np.ndarray) -> dict[str, float]:
    true, pred = confusion.sum(axis=1), confusion.sum(axis=0)
    out = {}
    for i, name in enumerate(CLASS_NAMES):
        union = true[i] + pred[i] - confusion[i, i]
        out[name] = float(confusion[i, i] / union) if union else math.nan
    return out


def mean_iou(confusion: np.ndarray) -> float:
    return _nanmean(list(per_class_iou(confusion).values()))


def _gaussian_kernel(size: int = 7, sigma: float = 5.0) -> np.ndarray:
    """MATLAB's ``fspecial('gaussian', 7, 5)``, the kernel of Margolin et al.'s reference code."""
    r = np.arange(size) - (size - 1) / 2
    k = np.exp(-(r[:, None] ** 2 + r[None, :] ** 2) / (2 * sigma**2))
    return k / k.sum()


def weighted_f_measure(foreground: np.ndarray, gt: np.ndarray, beta2: float = BETA2) -> float:
    """F^w_beta of a foreground map in [0, 1] against a binary ground truth (Margolin et al. 2014).

    Errors ``E = |FG - GT|`` are spread over the ground truth's neighbourhood (each
    background pixel takes the error of its nearest foreground pixel, then a 7x7 Gaussian
    with sigma 5 smooths, and a foreground pixel keeps the smaller of its own and the
    smoothed error), and background errors are weighted by ``2 - exp(ln(0.5) / 5 * d)``
    with ``d`` the distance to the foreground. Weighted recall is ``1 - mean(Ew on GT)``,
    weighted precision ``TPw / (TPw + FPw)``. ``nan`` when the ground truth is empty.
    """
    gt = gt.astype(bool)
    if not gt.any():
        return math.nan
    fg = foreground.astype(np.float64)
    err = np.abs(fg - gt)
    dist, (iy, ix) = ndimage.distance_transform_edt(~gt, return_indices=True)
    spread = err[iy, ix]  # on GT pixels the nearest GT pixel is the pixel itself
    smoothed = ndimage.correlate(spread, _gaussian_kernel(), mode="constant", cval=0.0)
    min_err = err.copy()
    better = gt & (smoothed < err)
    min_err[better] = smoothed[better]
    importance = np.where(gt, 1.0, 2.0 - np.exp(math.log(0.5) / 5.0 * dist))
    ew = min_err * importance
    tpw = gt.sum() - ew[gt].sum()
    fpw = ew[~gt].sum()
    recall = 1.0 - ew[gt].mean()
    precision = tpw / (np.finfo(float).eps + tpw + fpw)
    return float((1 + beta2) * recall * precision / (np.finfo(float).eps + beta2 * precision + recall))


def weighted_f_per_class(targets: np.ndarray, preds: np.ndarray) -> dict[str, float]:
    """Mean F^w_beta of each class's binary map over the images (``N x m x m``) whose truth holds it."""
    out = {}
    for c, name in enumerate(CLASS_NAMES):
        scores = [weighted_f_measure(p == c, t == c) for t, p in zip(targets, preds, strict=True)]
        out[name] = _nanmean(scores)
    out[MEAN] = _nanmean([out[n] for n in CLASS_NAMES])
    return out
