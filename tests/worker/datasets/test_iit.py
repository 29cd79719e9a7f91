import numpy as np
import pytest

from core.datasets.catalog import DatasetSpec
from tests.worker.fixtures import write_iit
from worker.datasets import DatasetError, load_splits


def spec(root):
    return DatasetSpec("iit-mini", "iit_aff", root)


def test_one_crop_per_object_box(tmp_path):
    root = write_iit(tmp_path / "iit", stems=tuple(str(i) for i in range(6)))
    splits = load_splits(spec(root), 32, cache_dir=tmp_path / "cache")
    assert len(splits.train) + len(splits.val) + len(splits.test) == 12  # 6 images x 2 boxes
    masks = np.concatenate([splits.train.masks, splits.val.masks, splits.test.masks])
    assert set(np.unique(masks)) == {0, 1, 2}  # 5/9 -> grasp, 1/2 -> dont_grasp
    # an image's two objects stay in one split: test holds an even number of crops
    assert len(splits.test) % 2 == 0


def test_without_object_labels_the_mask_foreground_is_the_crop(tmp_path):
    root = write_iit(tmp_path / "iit", boxes=False)
    splits = load_splits(spec(root), 32, cache_dir=tmp_path / "cache")
    assert len(splits.train) + len(splits.val) + len(splits.test) == 5


def test_missing_label_directory(tmp_path):
    root = write_iit(tmp_path / "iit")
    for p in (root / "affordances_labels").iterdir():
        p.unlink()
    (root / "affordances_labels").rmdir()
    with pytest.raises(DatasetError, match="expected a 'affordances_labels' directory"):
        load_splits(spec(root), 32, cache_dir=tmp_path / "cache")


def test_unknown_affordance_id(tmp_path):
    root = write_iit(tmp_path / "iit")
    (root / "affordances_labels" / "3.txt").write_text("0 12\n0 0\n")
    (root / "rgb" / "3.jpg").unlink()
    from PIL import Image

    Image.fromarray(np.zeros((2, 2, 3), np.uint8)).save(root / "rgb" / "3.jpg")
    with pytest.raises(DatasetError, match=r"3\.txt: label ids \[12\]"):
        load_splits(spec(root), 32, cache_dir=tmp_path / "cache")


def test_malformed_grid_is_unreadable(tmp_path):
    root = write_iit(tmp_path / "iit", stems=tuple(str(i) for i in range(30)))
    (root / "affordances_labels" / "7.txt").write_text("0 1 2\n0 1\n")
    splits = load_splits(spec(root), 32, cache_dir=tmp_path / "cache")
    assert splits.skipped == 1 and "7.txt" in splits.skipped_examples[0]
