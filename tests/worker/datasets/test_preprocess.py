import numpy as np
import pytest

from worker.datasets.base import DatasetError
from worker.datasets.preprocess import (
    clip_box,
    crop_object,
    foreground_box,
    pad_to_square,
    resize_mask,
    to_three_class,
)


def test_foreground_box_and_empty():
    mask = np.zeros((10, 12), np.uint8)
    mask[2:5, 3:9] = 1
    assert foreground_box(mask) == (3, 2, 8, 4)
    assert foreground_box(np.zeros((4, 4), np.uint8)) is None


def test_clip_box():
    assert clip_box((-3, 2, 20, 5), 10, 12) == (0, 2, 11, 5)
    assert clip_box((15, 0, 20, 3), 10, 12) is None


def test_pad_to_square_centres_with_zeros():
    a = np.ones((2, 4), np.uint8)
    out = pad_to_square(a)
    assert out.shape == (4, 4)
    assert out[1:3].all() and not out[0].any() and not out[3].any()
    tall = pad_to_square(np.ones((5, 2, 3), np.uint8))
    assert tall.shape == (5, 5, 3)
    assert tall[:, 1:3].all() and not tall[:, 0].any() and not tall[:, 3:].any()  # odd gap: extra column after


def test_resize_mask_is_nearest_and_keeps_ids():
    mask = np.zeros((8, 8), np.uint8)
    mask[:, 4:] = 2
    mask[:4, :4] = 1
    out = resize_mask(mask, 4)
    assert set(np.unique(out)) == {0, 1, 2}
    assert (out[:2, :2] == 1).all() and (out[:, 2:] == 2).all() and (out[2:, :2] == 0).all()


def test_crop_object_crops_pads_and_resizes():
    image = np.zeros((20, 30, 3), np.uint8)
    mask = np.zeros((20, 30), np.uint8)
    mask[5:9, 10:18] = 1  # 8 wide, 4 tall
    mask[5:9, 18:26] = 2  # object box: x 10..25 (16 wide), y 5..8 (4 tall)
    image[mask > 0] = 200
    img, m = crop_object(image, mask, 16)
    assert img.shape == (16, 16, 3) and m.shape == (8, 8)
    # a 16x4 box padded to 16x16: rows 6..9 hold the object, i.e. rows 3..4 at mask size
    assert not m[:3].any() and not m[5:].any()
    assert (m[3:5, :4] == 1).all() and (m[3:5, 4:] == 2).all()
    assert img[7, 0].tolist() == [200, 200, 200] and img[0, 0].tolist() == [0, 0, 0]


def test_crop_object_with_box_and_empty_mask():
    mask = np.zeros((10, 10), np.uint8)
    assert crop_object(np.zeros((10, 10, 3), np.uint8), mask, 8) is None
    img, m = crop_object(np.zeros((10, 10, 3), np.uint8), mask, 8, box=(0, 0, 9, 9))
    assert img.shape == (8, 8, 3) and not m.any()


def test_to_three_class_maps_grasp_and_others():
    label = np.array([[0, 1, 2], [7, 3, 5]])
    out = to_three_class(label, frozenset({1, 7}), frozenset(range(1, 8)), "x.mat")
    assert out.tolist() == [[0, 1, 2], [1, 2, 2]]


def test_to_three_class_refuses_unknown_ids():
    with pytest.raises(DatasetError, match=r"x\.mat: label ids \[8\]"):
        to_three_class(np.array([[0, 8]]), frozenset({1}), frozenset(range(1, 8)), "x.mat")
