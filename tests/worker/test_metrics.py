import math

import numpy as np
import pytest

from worker.descriptors import angle_difference, grasp_descriptor_errors, image_errors, principal_axis
from worker.metrics import (
    confusion_matrix,
    mean_iou,
    per_class_accuracy,
    per_class_iou,
    weighted_f_measure,
    weighted_f_per_class,
)


def test_accuracy_and_iou_on_a_known_confusion():
    target = np.array([[0, 0, 1, 1], [2, 2, 2, 2]])
    pred = np.array([[0, 1, 1, 1], [2, 2, 0, 0]])
    conf = confusion_matrix(target, pred)
    assert conf.tolist() == [[1, 1, 0], [0, 2, 0], [2, 0, 2]]
    acc = per_class_accuracy(conf)
    assert acc == {"background": 0.5, "grasp": 1.0, "dont_grasp": 0.5, "mean": pytest.approx(2 / 3)}
    iou = per_class_iou(conf)
    assert iou == {"background": pytest.approx(1 / 4), "grasp": pytest.approx(2 / 3), "dont_grasp": 0.5}
    assert mean_iou(conf) == pytest.approx((1 / 4 + 2 / 3 + 1 / 2) / 3)


def test_absent_class_is_nan_and_left_out_of_the_mean():
    acc = per_class_accuracy(confusion_matrix(np.zeros((2, 2)), np.zeros((2, 2))))
    assert acc["background"] == 1.0 and math.isnan(acc["grasp"]) and acc["mean"] == 1.0


def square(n=24, lo=6, hi=18):
    gt = np.zeros((n, n), bool)
    gt[lo:hi, lo:hi] = True
    return gt


def test_weighted_f_extremes():
    gt = square()
    assert weighted_f_measure(gt.astype(float), gt) == pytest.approx(1.0)
    assert weighted_f_measure(np.zeros(gt.shape), gt) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(weighted_f_measure(np.ones(gt.shape), np.zeros(gt.shape, bool)))


def test_weighted_f_all_foreground_prediction():
    """Recall 1; every background pixel is a false positive weighted by 2 - exp(ln(0.5)/5 * d)."""
    from scipy import ndimage

    gt = square()
    dist = ndimage.distance_transform_edt(~gt)
    fpw = (2 - np.exp(np.log(0.5) / 5 * dist[~gt])).sum()
    precision = gt.sum() / (gt.sum() + fpw)
    assert weighted_f_measure(np.ones(gt.shape), gt) == pytest.approx(2 * precision / (1 + precision))


def test_weighted_f_penalises_far_errors_more_than_near_ones():
    gt = square()
    near, far = gt.copy(), gt.copy()
    near[5, 6:18] = True  # one row just above the square
    far[0, 6:18] = True  # same number of pixels, far away
    assert 1 > weighted_f_measure(near, gt) > weighted_f_measure(far, gt) > 0.5


def test_weighted_f_uniform_half_map():
    """A constant 0.5 map: E = 0.5 everywhere on and near the object."""
    gt = square()
    score = weighted_f_measure(np.full(gt.shape, 0.5), gt)
    assert 0.2 < score < 0.6


def test_weighted_f_per_class_averages_images_holding_the_class():
    t = np.zeros((2, 8, 8), np.uint8)
    t[:, 2:6, 2:6] = 1
    t[0, 0, :] = 2
    p = t.copy()
    f = weighted_f_per_class(t, p)
    assert f["background"] == pytest.approx(1) and f["grasp"] == pytest.approx(1)
    assert f["dont_grasp"] == pytest.approx(1) and f["mean"] == pytest.approx(1)


def test_principal_axis_of_a_diagonal_bar():
    m = np.zeros((20, 20), bool)
    for i in range(3, 17):
        m[i, i] = m[i, i - 1] = True
    angle, ratio = principal_axis(m)
    assert angle == pytest.approx(45, abs=3) and ratio > 10


def test_angle_difference_is_modulo_180():
    assert angle_difference(5, 175) == 10
    assert angle_difference(0, 90) == 90
    assert angle_difference(30, 210) == 0


def test_descriptors_on_a_shifted_and_rotated_handle():
    m = 20
    target = np.zeros((m, m), np.uint8)
    target[8:10, 2:12] = 1  # horizontal handle: barycenter x 6.5, y 8.5
    target[6:12, 12:16] = 2  # object extent: x 2..15 (W 14), y 6..11 (H 6)
    pred = np.zeros((m, m), np.uint8)
    pred[2:12, 8:10] = 1  # vertical handle: barycenter x 8.5, y 6.5
    errs = image_errors(target, pred)
    assert errs["barycenter_x"] == pytest.approx(2 / m) and errs["barycenter_y"] == pytest.approx(2 / m)
    assert errs["width"] == pytest.approx((14 - 2) / m) and errs["height"] == pytest.approx((10 - 6) / m)
    assert errs["orientation_degrees"] == pytest.approx(90)


def test_orientation_is_skipped_for_round_grasp_masks_and_misses_are_counted():
    target = np.zeros((2, 10, 10), np.uint8)
    target[:, 3:7, 3:7] = 1  # a square: not elongated
    pred = target.copy()
    pred[1] = 0  # the second prediction misses the grasp entirely
    out = grasp_descriptor_errors(target, pred)
    assert out["orientation_degrees"]["count"] == 0 and out["orientation_degrees"]["mean"] is None
    assert out["barycenter_x"]["count"] == 1 and out["barycenter_x"]["mean"] == 0.0
    assert out["grasp_missed"] == 1
