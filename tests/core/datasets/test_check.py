"""Checking a dataset tree: counts and class balance of a good one, every problem of a bad one named by file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io
from PIL import Image

from core.datasets.catalog import (
    SYNTHETIC_IMAGES,
    DatasetSpec,
    UnknownDatasetError,
    catalog_entries,
    get_dataset,
    list_datasets,
    register_dataset,
    write_manifest,
)
from core.datasets.check import DatasetProblems, check_dataset
from core.datasets.layouts import DEFAULT_TEST_FRACTION
from tests.worker.fixtures import write_folder, write_iit, write_umd
from worker.datasets import load_splits
from worker.datasets.synthetic import DEFAULT_N_IMAGES


@pytest.mark.parametrize(("kind", "write"), [("umd", write_umd), ("iit_aff", write_iit), ("folder", write_folder)])
def test_counts_are_the_workers_splits(tmp_path, kind, write):
    root = write(tmp_path / kind)
    stats = check_dataset(kind, root)
    splits = load_splits(DatasetSpec("x", kind, root), 32, cache_dir=tmp_path / "cache")
    assert stats.counts == {"images": stats.counts["images"], "train": len(splits.train), "val": len(splits.val),
                            "test": len(splits.test)}
    assert sum(stats.class_balance.values()) == pytest.approx(1, abs=1e-5)
    assert all(0 < share < 1 for share in stats.class_balance.values())


def test_class_balance_is_the_share_of_mask_pixels(tmp_path):
    root = write_folder(tmp_path / "f", n=3, height=24, width=32)
    for i in range(3):
        mask = np.zeros((24, 32), np.uint8)
        mask[:6], mask[6:9] = 1, 2
        Image.fromarray(mask).save(root / "masks" / f"img{i}.png")
    assert check_dataset("folder", root).class_balance == {"background": 0.625, "grasp": 0.25, "dont_grasp": 0.125}


def test_every_problem_is_named_with_its_file(tmp_path):
    root = write_umd(tmp_path / "umd")
    tools = root / "tools"
    (tools / "knife_01" / "knife_01_00000001_rgb.jpg").write_bytes(b"not a jpeg")
    scipy.io.savemat(tools / "knife_02" / "knife_02_00000002_label.mat", {"gt_label": np.full((30, 40), 9, np.uint8)})
    (tools / "mug_01" / "mug_01_00000003_label.mat").unlink()
    scipy.io.savemat(tools / "mug_01" / "mug_01_00000009_label.mat", {"gt_label": np.zeros((30, 40), np.uint8)})
    with pytest.raises(DatasetProblems) as refused:
        check_dataset("umd", root, names_from=root)
    problems = refused.value.problems
    assert len(problems) == 4, problems
    assert any(p.startswith("tools/mug_01/mug_01_00000009_label.mat: no image pairs with this label") for p in problems)
    assert any(p.startswith("tools/knife_01/knife_01_00000001_rgb.jpg: cannot decode image") for p in problems)
    assert any(p.startswith("tools/knife_02/knife_02_00000002_label.mat: label ids [9] are outside") for p in problems)
    assert any(p.startswith("tools/mug_01/mug_01_00000003_label.mat: missing label file for mug_01_00000003_rgb.jpg")
               for p in problems)
    assert not any(str(tmp_path) in p for p in problems)


def test_wrong_layout_and_too_few_groups(tmp_path):
    root = write_folder(tmp_path / "f", n=2)
    with pytest.raises(DatasetProblems, match=r"expected a 'tools' directory"):
        check_dataset("umd", root)
    with pytest.raises(DatasetProblems, match=r"2 group\(s\) of images; at least 3"):
        check_dataset("folder", root)


def test_the_check_stops_after_a_bounded_number_of_problems(tmp_path):
    root = write_folder(tmp_path / "f", n=30)
    for mask in (root / "masks").iterdir():
        Image.fromarray(np.full((24, 32), 7, np.uint8)).save(mask)
    with pytest.raises(DatasetProblems) as refused:
        check_dataset("folder", root, max_problems=5)
    assert len(refused.value.problems) == 6 and "stopped after 5 problems" in refused.value.problems[-1]


# -- the catalog: who sees what -------------------------------------------------------------
def test_a_teams_dataset_is_seen_by_that_team_only(tmp_path):
    datasets = tmp_path / "datasets"
    (tmp_path / "pub").mkdir()
    register_dataset("public", "folder", tmp_path / "pub", datasets)
    (datasets / "mine").mkdir()
    write_manifest(datasets / "mine", {"kind": "folder", "path": None, "options": {}, "team_id": 7,
                                       "counts": {"images": 6, "train": 3, "val": 1, "test": 2},
                                       "class_balance": {"background": 0.5, "grasp": 0.25, "dont_grasp": 0.25}})
    assert [d.name for d in list_datasets(datasets, team_id=7)] == ["mine", "public", "synthetic"]
    assert [d.name for d in list_datasets(datasets, team_id=8)] == ["public", "synthetic"]
    assert [d.name for d in list_datasets(datasets)] == ["public", "synthetic"]
    assert [d.name for d in list_datasets(datasets, every_team=True)] == ["mine", "public", "synthetic"]
    assert get_dataset("mine", datasets, team_id=7).path == datasets / "mine"
    with pytest.raises(UnknownDatasetError) as unknown:
        get_dataset("mine", datasets, team_id=8)
    assert unknown.value.known == ["public", "synthetic"]
    mine = next(e for e in catalog_entries(datasets, team_id=7) if e.spec.name == "mine")
    assert (mine.team_id, mine.counts["test"], mine.class_balance["grasp"]) == (7, 2, 0.25)


def test_synthetic_counts_follow_its_options():
    assert SYNTHETIC_IMAGES == DEFAULT_N_IMAGES and DEFAULT_TEST_FRACTION == 0.2
    synthetic = catalog_entries(Path("/nonexistent"))[0]
    assert synthetic.counts == {"images": 3000, "train": 2040, "val": 360, "test": 600}
    assert synthetic.class_balance is None


def test_files_too_large_to_decode_are_refused_from_their_sizes(tmp_path):
    root = write_iit(tmp_path / "iit")
    (root / "affordances_labels" / "1.txt").write_text("0 " * 60_000)
    (root / "object_labels" / "2.txt").write_text("1 0 0 1 1\n" * 110_000)
    with pytest.raises(DatasetProblems) as refused:
        check_dataset("iit_aff", root, names_from=root)
    assert refused.value.problems == [
        "affordances_labels/1.txt: 120000 bytes is far more than a label of the 60x30 image 1.jpg takes",
        f"object_labels/2.txt: over {1 << 20} bytes of object boxes"]
