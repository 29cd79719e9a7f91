"""The real-size dataset benchmark: its memory sampler, its epoch and growth arithmetic, and a tiny run end to end."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from benchmarks import bench_dataset, umd_sized
from benchmarks.dataset_steps import EPOCH_PREFIX
from benchmarks.rss_sampler import run_sampled

MIB = 1024


def test_the_sampler_sees_a_process_grow_and_its_peak():
    code = "import time; b = bytearray(200 * 2**20); time.sleep(1.0); del b; time.sleep(0.6)"
    run = run_sampled([sys.executable, "-c", code], interval_s=0.1)
    assert run.returncode == 0 and len(run.samples) >= 5
    assert run.peak_kib >= 200 * MIB and run.peak_sampled_kib() >= 200 * MIB
    assert run.samples[-1][1] < 150 * MIB  # freed before the end
    assert all(s[1] >= s[2] for s in run.samples)  # VmRSS holds RssAnon


def test_epoch_lines_become_times_from_the_start_and_rates():
    stderr = "noise\n" + EPOCH_PREFIX + json.dumps({"start": 105.0, "end": 125.0, "cpu_seconds": 16.0, "images": 640})
    (epoch,) = bench_dataset.epochs_of(stderr, started_at=100.0)
    assert epoch == {"epoch": 1, "start_s": 5.0, "end_s": 25.0, "seconds": 20.0, "cpu_seconds": 16.0,
                     "images": 640, "images_per_s": 32.0, "images_per_cpu_s": 40.0}


def test_growth_compares_the_first_and_last_quarter_of_the_span_only():
    samples = [[0.0, 50 * MIB, 40 * MIB, 10 * MIB]]  # before the span: ignored
    samples += [[t, (100 + t) * MIB, (80 + t) * MIB, 20 * MIB] for t in range(10, 51)]
    g = bench_dataset.growth(samples, 10, 50)
    assert g["samples_first"] == 11 and g["samples_last"] == 11
    assert g["vm_rss_growth_kib"] == pytest.approx(30 * MIB) and g["rss_file_growth_kib"] == 0
    assert g["vm_rss_first_range_kib"] == [110 * MIB, 120 * MIB] and g["peak_in_span_kib"] == 150 * MIB
    assert bench_dataset.growth(samples[:1], 10, 50) == {"samples_first": 0, "samples_last": 0}


@pytest.mark.slow
def test_a_tiny_dataset_end_to_end(tmp_path: Path):
    frames = tmp_path / "umd"
    assert umd_sized.main([str(frames), "--frames", "24", "--width", "96", "--height", "72", "--instances", "8",
                           "--processes", "1"]) == 0
    out = tmp_path / "dataset.json"
    assert bench_dataset.main(["--frames-dir", str(frames), "--epochs", "2", "--bench-rounds", "2",
                               "--bench-seconds", "0.5", "--interval", "0.1", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["finished"] and record["dataset"]["frames"] == 24 and record["dataset"]["instances"] == 8
    registration = record["registration"]
    assert registration["snapshot"]["files"] == 48 and len(registration["snapshot"]["snapshot"]) == 64
    assert [s["input_size"] for s in record["preprocessing"]["sizes"]] == [32, 46]
    assert [s["decoded"] for s in record["preprocessing"]["sizes"]] == [True, False]
    assert sum(record["preprocessing"]["sizes"][0][k] for k in ("n_train", "n_val", "n_test")) == 24
    training = record["training"]
    assert [e["epoch"] for e in training["epochs"]] == [1, 2]
    assert training["epochs"][0]["images"] == training["result"]["n_train"]  # fewer than a batch: all of them
    assert training["epochs"][0]["end_s"] <= training["epochs"][1]["start_s"]
    assert training["memory"]["peak_kib"] > 100 * MIB and training["memory"]["samples"]
    assert len(record["bench_train"]) == 2 and all(b["input_size"] == 46 for b in record["bench_train"])
    cold = record["training_cold"]  # a fresh data directory: this evaluate decoded the dataset itself
    assert [e["epoch"] for e in cold["epochs"]] == [1] and cold["result"]["n_train"] == training["result"]["n_train"]
    assert cold["result"]["data_seconds"] > training["result"]["data_seconds"]


def test_a_work_dir_that_is_not_empty_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    (tmp_path / "umd" / "tools").mkdir(parents=True)
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "x").write_text("")
    with pytest.raises(SystemExit) as exc:
        bench_dataset.main(["--frames-dir", str(tmp_path / "umd"), "--work-dir", str(tmp_path / "work")])
    assert exc.value.code == 2 and "is not empty" in capsys.readouterr().err
