"""The real-size UMD generator: the published layout, read by the project's own UMD reader with the right classes,
deterministic, resumable, and refusing a directory written with other settings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmarks import umd_sized
from core.datasets.catalog import DatasetSpec
from core.datasets.layouts import read_umd_label
from worker.datasets import load_splits, umd

ARGS = ["--frames", "12", "--width", "64", "--height", "48", "--instances", "6", "--processes", "1"]


def _content(path: Path) -> bytes:
    """A file's bytes; a .mat file's label array (its header carries the time it was written)."""
    return read_umd_label(path).tobytes() if path.suffix == ".mat" else path.read_bytes()


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    root = tmp_path / "umd"
    assert umd_sized.main([str(root), *ARGS]) == 0
    return root


def test_the_reader_lists_every_frame_by_instance_and_decodes_the_right_classes(tiny: Path):
    items = umd.list_items(tiny)
    assert len(items) == 12
    assert {it.group for it in items} == set(umd_sized.INSTANCES[:6])
    assert len({n.rsplit("_", 1)[0] for n in umd_sized.INSTANCES[:6]}) == 6  # six tool categories
    for item in items:
        (obj,) = item.load()
        assert obj.image.shape == (48, 64, 3) and obj.mask.shape == (48, 64)
        assert set(np.unique(obj.mask)) == {0, 1, 2}  # background, grasp (the handle), dont_grasp (the part)
        _, handle_id, part_id = umd_sized.CATEGORIES[item.group.rsplit("_", 1)[0]]
        label = read_umd_label(Path(item.key).with_name(Path(item.key).name.replace("_rgb.jpg", "_label.mat")))
        assert set(np.unique(label)) == {0, handle_id, part_id}
        assert np.array_equal(obj.mask == 1, label == handle_id) and np.array_equal(obj.mask == 2, label == part_id)
        depth = Image.open(Path(item.key.replace("_rgb.jpg", "_depth.png")))
        assert depth.mode == "I;16" and depth.size == (64, 48)
        near = np.asarray(depth)[label > 0].mean()
        assert near < np.asarray(depth)[label == 0].mean()  # the object is nearer than the table


def test_the_worker_preprocesses_it(tiny: Path, tmp_path: Path):
    splits = load_splits(DatasetSpec("tiny", "umd", tiny), 32, cache_dir=tmp_path / "cache")
    assert len(splits.train) + len(splits.val) + len(splits.test) == 12 and splits.skipped == 0
    assert splits.empty_masks == 0


def test_a_frame_is_a_function_of_the_seed_and_a_rerun_skips_complete_frames(tiny: Path, tmp_path: Path,
                                                                                capsys: pytest.CaptureFixture[str]):
    other = tmp_path / "again"
    assert umd_sized.main([str(other), *ARGS]) == 0
    for path in sorted((tiny / "tools").glob("*/*")):
        assert _content(path) == _content(other / path.relative_to(tiny)), path
    capsys.readouterr()
    victim = next((tiny / "tools").glob("*/*_depth.png"))
    victim.unlink()
    assert umd_sized.main([str(tiny), *ARGS]) == 0
    out = capsys.readouterr().out
    assert '"written": 1' in out and '"skipped_complete": 11' in out
    assert victim.is_file() and not list((tiny / "tools").glob("*/.*"))


def test_other_settings_on_the_same_directory_are_refused(tiny: Path):
    with pytest.raises(SystemExit, match="written with other settings"):
        umd_sized.main([str(tiny), *ARGS[:-2], "--seed", "1", "--processes", "1"])


def test_more_processes_write_the_same_bytes(tiny: Path, tmp_path: Path):
    parallel = tmp_path / "parallel"
    assert umd_sized.main([str(parallel), *ARGS[:-1], "2"]) == 0
    assert sorted(p.relative_to(parallel) for p in (parallel / "tools").glob("*/*")) == \
        sorted(p.relative_to(tiny) for p in (tiny / "tools").glob("*/*"))
    for path in sorted((tiny / "tools").glob("*/*")):
        assert _content(path) == _content(parallel / path.relative_to(tiny)), path
