import numpy as np
import pytest
from PIL import Image

from core.datasets.catalog import DatasetSpec
from tests.worker.fixtures import write_folder
from worker.datasets import DatasetError, load_splits


def spec(root):
    return DatasetSpec("pairs", "folder", root)


def test_folder_pairs(tmp_path):
    root = write_folder(tmp_path / "pairs")
    splits = load_splits(spec(root), 40, cache_dir=tmp_path / "cache")
    assert len(splits.train) + len(splits.val) + len(splits.test) == 6
    assert splits.train.images.shape[1:] == (40, 40, 3) and splits.train.masks.shape[1:] == (20, 20)


def test_mask_values_outside_the_three_classes(tmp_path):
    root = write_folder(tmp_path / "pairs")
    Image.fromarray(np.full((24, 32), 3, np.uint8)).save(root / "masks" / "img2.png")
    with pytest.raises(DatasetError, match=r"img2\.png: mask values \[3\]"):
        load_splits(spec(root), 40, cache_dir=tmp_path / "cache")


def test_rgb_mask_is_refused(tmp_path):
    root = write_folder(tmp_path / "pairs")
    Image.fromarray(np.zeros((24, 32, 3), np.uint8)).save(root / "masks" / "img1.png")
    with pytest.raises(DatasetError, match=r"img1\.png: expected a single-channel mask"):
        load_splits(spec(root), 40, cache_dir=tmp_path / "cache")


def test_missing_masks_dir(tmp_path):
    (tmp_path / "pairs" / "images").mkdir(parents=True)
    with pytest.raises(DatasetError, match="expected a 'masks' directory"):
        load_splits(spec(tmp_path / "pairs"), 40, cache_dir=tmp_path / "cache")


def test_no_path(tmp_path):
    with pytest.raises(DatasetError, match="has no path"):
        load_splits(DatasetSpec("pairs", "folder", None), 40, cache_dir=tmp_path / "cache")
