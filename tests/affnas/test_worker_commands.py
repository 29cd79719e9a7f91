"""The real ``affnas`` console script in a subprocess (CONTRACT §3)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from core.datasets.catalog import register_dataset
from tests.worker.fixtures import write_genome

AFFNAS = Path(sys.executable).with_name("affnas")


def run(args, data_dir, timeout=300):
    env = {**os.environ, "AFFNAS_DATA_DIR": str(data_dir)}
    return subprocess.run([str(AFFNAS), *args], capture_output=True, text=True, env=env, timeout=timeout)


@pytest.fixture
def data_dir(tmp_path):
    d = tmp_path / "data"
    register_dataset("syn-small", "synthetic", None, d / "datasets", options={"n_images": 120})
    return d


def test_bench_train_prints_images_per_s(tmp_path, data_dir):
    genome = write_genome(tmp_path / "g.json")
    proc = run(["bench-train", str(genome), "--seconds", "0.5", "--threads", "1", "--batch", "8"], data_dir)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["images_per_s"] > 0 and out["batch"] == 8 and out["threads"] == 1


def test_evaluate_prints_the_contract_keys(tmp_path, data_dir):
    genome = write_genome(tmp_path / "g.json")
    proc = run(["evaluate", str(genome), "--dataset", "syn-small", "--epochs", "1", "--seed", "2"], data_dir)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out["val_accuracy"]) == {"background", "grasp", "dont_grasp", "mean"}
    for key in ("val_loss", "penalty", "epochs_run", "train_seconds"):
        assert key in out
    assert out["epochs_run"] == 1
    assert out["penalty"] == pytest.approx(1 - out["val_accuracy"]["mean"])


def test_evaluate_unknown_dataset_lists_known_names(tmp_path, data_dir):
    genome = write_genome(tmp_path / "g.json")
    proc = run(["evaluate", str(genome), "--dataset", "nope"], data_dir)
    assert proc.returncode == 2
    assert "unknown dataset 'nope'" in proc.stderr and "syn-small" in proc.stderr and "synthetic" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_evaluate_bad_dataset_path_exits_2(tmp_path, data_dir):
    root = tmp_path / "umd"
    root.mkdir()
    register_dataset("umd-bad", "umd", root, data_dir / "datasets")
    genome = write_genome(tmp_path / "g.json")
    proc = run(["evaluate", str(genome), "--dataset", "umd-bad"], data_dir)
    assert proc.returncode == 2
    assert f"{root}: expected a 'tools' directory" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_genome_and_bad_arguments_exit_2(tmp_path, data_dir):
    bad = tmp_path / "bad.json"
    bad.write_text('{"input_size": 32, "head_filters": 8, "blocks": []}')
    proc = run(["bench-train", str(bad), "--seconds", "1"], data_dir)
    assert proc.returncode == 2 and "blocks" in proc.stderr
    proc = run(["evaluate", str(tmp_path / "missing.json"), "--dataset", "synthetic"], data_dir)
    assert proc.returncode == 2 and "no such genome file" in proc.stderr
    genome = write_genome(tmp_path / "g.json")
    proc = run(["bench-train", str(genome), "--batch", "0"], data_dir)
    assert proc.returncode == 2 and "--batch" in proc.stderr


def test_describe_does_not_import_torch(tmp_path):
    genome = write_genome(tmp_path / "g.json")
    code = (
        "import sys; from affnas.cli import main; "
        f"rc = main(['describe', {str(genome)!r}]); "
        "assert 'torch' not in sys.modules, 'torch imported'; sys.exit(rc)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_worker_command_is_registered():
    from affnas.cli import build_parser
    from affnas.worker_commands import run_worker

    args = build_parser().parse_args(["worker", "--burst", "--threads", "2", "--name", "w7"])
    assert args.handler is run_worker and args.burst and args.threads == 2 and args.name == "w7"
    args = build_parser().parse_args(["worker"])
    assert not args.burst and args.threads is None and args.name is None
