"""`affnas dataset add --check` and `affnas dataset list`, run as the real console script."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from core.datasets.catalog import write_manifest
from tests.worker.fixtures import write_folder

AFFNAS = Path(sys.executable).parent / "affnas"


def affnas(data_dir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(AFFNAS), *args], env={**os.environ, "AFFNAS_DATA_DIR": str(data_dir)},
                          capture_output=True, text=True)


def test_add_check_records_counts_and_balance(tmp_path):
    root = write_folder(tmp_path / "folder")
    added = affnas(tmp_path / "data", "dataset", "add", "pairs", "--kind", "folder", "--path", str(root), "--check")
    assert added.returncode == 0, added.stderr
    out = json.loads(added.stdout)
    assert out["counts"]["images"] == 6 and sum(out["counts"][s] for s in ("train", "val", "test")) == 6
    assert set(out["class_balance"]) == {"background", "grasp", "dont_grasp"}
    manifest = json.loads((tmp_path / "data" / "datasets" / "pairs" / "dataset.json").read_text())
    assert manifest["counts"] == out["counts"] and "team_id" not in manifest


def test_add_check_refuses_a_broken_tree_naming_each_file(tmp_path):
    root = write_folder(tmp_path / "folder")
    Image.fromarray(np.full((24, 32), 9, np.uint8)).save(root / "masks" / "img1.png")
    (root / "images" / "img2.png").unlink()
    added = affnas(tmp_path / "data", "dataset", "add", "pairs", "--kind", "folder", "--path", str(root), "--check")
    assert added.returncode == 2
    assert "img1.png: mask values [9]" in added.stderr and "img2.png: no image pairs" in added.stderr
    assert not (tmp_path / "data" / "datasets" / "pairs").exists()


def test_list_shows_every_teams_datasets_to_the_operator(tmp_path):
    datasets = tmp_path / "data" / "datasets"
    (datasets / "theirs").mkdir(parents=True)
    write_manifest(datasets / "theirs", {"kind": "folder", "path": None, "options": {}, "team_id": 3})
    lines = [json.loads(line) for line in affnas(tmp_path / "data", "dataset", "list").stdout.splitlines()]
    assert [(d["name"], d.get("team_id")) for d in lines] == [("synthetic", None), ("theirs", 3)]
