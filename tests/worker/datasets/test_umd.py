import numpy as np
import pytest
import scipy.io

from core.datasets.catalog import DatasetSpec
from tests.worker.fixtures import write_umd
from worker.datasets import DatasetError, load_splits


def spec(root):
    return DatasetSpec("umd-mini", "umd", root)


def test_loads_umd_layout_into_three_classes(tmp_path):
    root = write_umd(tmp_path / "umd", instances=(*(f"knife_{i:02d}" for i in range(1, 6)), "mug_01"))
    splits = load_splits(spec(root), 32, cache_dir=tmp_path / "cache")
    assert len(splits.train) + len(splits.val) + len(splits.test) == 18
    for part in (splits.train, splits.val, splits.test):
        assert part.images.shape[1:] == (32, 32, 3) and part.images.dtype == np.uint8
        assert part.masks.shape[1:] == (16, 16)
    all_masks = np.concatenate([splits.train.masks, splits.val.masks, splits.test.masks])
    assert set(np.unique(all_masks)) == {0, 1, 2}
    assert splits.skipped == 0 and "umd" in splits.source


def test_splits_keep_instances_together(tmp_path):
    root = write_umd(tmp_path / "umd", instances=tuple(f"knife_{i:02d}" for i in range(1, 11)), views=2)
    splits = load_splits(spec(root), 32, cache_dir=tmp_path / "cache", val_fraction=0.2)
    # 10 instances x 2 views: test 2 instances, val 2 of the remaining 8, train 6 -- always whole instances
    assert (len(splits.test), len(splits.val), len(splits.train)) == (4, 4, 12)


def test_val_depends_on_seed_test_does_not(tmp_path):
    root = write_umd(tmp_path / "umd", instances=tuple(f"knife_{i:02d}" for i in range(1, 11)), views=1)
    a = load_splits(spec(root), 32, cache_dir=tmp_path / "cache", seed=0)
    b = load_splits(spec(root), 32, cache_dir=tmp_path / "cache", seed=1)
    assert np.array_equal(a.test.images, b.test.images)
    vals = [load_splits(spec(root), 32, cache_dir=tmp_path / "cache", seed=s).val.images for s in range(6)]
    assert any(not np.array_equal(vals[0], v) for v in vals[1:])


def test_missing_path(tmp_path):
    with pytest.raises(DatasetError, match="no such directory"):
        load_splits(spec(tmp_path / "nowhere"), 32, cache_dir=tmp_path / "cache")


def test_wrong_layout(tmp_path):
    (tmp_path / "umd").mkdir()
    with pytest.raises(DatasetError, match=r"umd: expected a 'tools' directory"):
        load_splits(spec(tmp_path / "umd"), 32, cache_dir=tmp_path / "cache")
    (tmp_path / "umd" / "tools" / "knife_01").mkdir(parents=True)
    with pytest.raises(DatasetError, match="no images found"):
        load_splits(spec(tmp_path / "umd"), 32, cache_dir=tmp_path / "cache")


def test_label_outside_known_ids_names_the_file(tmp_path):
    root = write_umd(tmp_path / "umd")
    bad = root / "tools" / "knife_02" / "knife_02_00000002_label.mat"
    scipy.io.savemat(bad, {"gt_label": np.full((30, 40), 9, np.uint8)})
    with pytest.raises(DatasetError, match=r"knife_02_00000002_label\.mat: label ids \[9\]"):
        load_splits(spec(root), 32, cache_dir=tmp_path / "cache")


def test_a_few_unreadable_files_are_skipped_and_counted(tmp_path):
    root = write_umd(tmp_path / "umd", instances=tuple(f"knife_{i:02d}" for i in range(1, 8)), views=3)
    (root / "tools" / "knife_03" / "knife_03_00000001_rgb.jpg").write_bytes(b"not a jpeg")
    splits = load_splits(spec(root), 32, cache_dir=tmp_path / "cache")
    assert splits.skipped == 1
    assert "knife_03_00000001_rgb.jpg" in splits.skipped_examples[0]
    assert len(splits.train) + len(splits.val) + len(splits.test) == 20


def test_many_unreadable_files_fail(tmp_path):
    root = write_umd(tmp_path / "umd")
    for p in list((root / "tools").glob("*/*_label.mat"))[:3]:
        p.write_bytes(b"garbage")
    with pytest.raises(DatasetError, match=r"3 of 12 files are unreadable.*label\.mat"):
        load_splits(spec(root), 32, cache_dir=tmp_path / "cache")


def test_too_few_instances_for_three_splits(tmp_path):
    root = write_umd(tmp_path / "umd", instances=("knife_01", "knife_02"))
    with pytest.raises(DatasetError, match="at least 3 groups"):
        load_splits(spec(root), 32, cache_dir=tmp_path / "cache")
