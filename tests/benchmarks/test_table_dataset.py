"""The real-size dataset table from a hand-made ``bench_dataset`` record: its rows, speed line and goals."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

from benchmarks import tables
from benchmarks.bench_dataset import growth
from benchmarks.table_dataset import dataset_rows, dataset_runs, dataset_source

MIB = 1024


def _record() -> dict[str, Any]:
    samples: list[list[float]] = [[t, 900 * MIB + (5 * MIB if t % 2 else 0), 700 * MIB, 200 * MIB]
                                  for t in range(10, 51)]
    return {
        "command": ["python", "-m", "benchmarks.bench_dataset", "--frames-dir", "/d"],
        "commit": "abcdef0123", "dirty": False, "finished": True, "wall_s": 600.0,
        "machine": {"cpus": 2, "platform": "Linux", "python": "3.11", "load_average_at_start": [3.0, 2.5, 2.0]},
        "settings": {"genome": {"input_size": 46}, "threads": 1, "batch": 64, "goal_rss_kib": 1536 * MIB, "nice": 19},
        "dataset": {"frames": 10_000, "instances": 105, "disk_bytes": 3 * 2**30,
                    "generator": {"width": 640, "height": 480}},
        "registration": {"seconds": 42.0, "snapshot": {"files": 20_000}, "load_average_after": [3.1, 2.6, 2.1],
                         "memory": {"peak_kib": 120 * MIB, "peak_anon_sampled_kib": 60 * MIB}},
        "preprocessing": {"seconds": 300.0, "load_average_after": [3.2, 2.7, 2.2],
                          "memory": {"peak_kib": 1800 * MIB, "peak_anon_sampled_kib": 1700 * MIB},
                          "sizes": [{"input_size": 32, "seconds": 290.0, "decoded": True, "n_train": 6800,
                                     "n_val": 1200, "n_test": 2000},
                                    {"input_size": 46, "seconds": 10.0, "decoded": False, "n_train": 6800,
                                     "n_val": 1200, "n_test": 2000}]},
        "training": {"seconds": 100.0, "result": {"n_train": 6800, "data_seconds": 3.0},
                     "epochs": [{"images": 6784, "seconds": 40.0, "cpu_seconds": 32.0, "images_per_s": 169.6,
                                 "images_per_cpu_s": 212.0, "start_s": 10, "end_s": 50}],
                     "span": growth(samples, 10, 50),
                     "memory": {"peak_kib": 1000 * MIB, "peak_anon_sampled_kib": 700 * MIB, "samples": samples}},
        "training_cold": {"seconds": 200.0, "result": {"n_train": 6800, "data_seconds": 150.0}, "epochs": [],
                          "memory": {"peak_kib": 1400 * MIB, "peak_anon_sampled_kib": 1200 * MIB}},
        "bench_train": [{"images_per_s": r, "images_per_cpu_s": r * 1.5} for r in (180.0, 200.0, 220.0)],
    }


def test_the_table_gives_each_step_the_speed_against_bench_train_and_the_goals():
    text = "\n".join(dataset_rows(_record()))
    assert "| registration | `affnas dataset add` of 10,000 frames (lists, hashes 20,000 files" in text
    assert "| 42.0 s | 120 MiB | 60 MiB |" in text
    assert "| preprocessing 32 px | decodes every frame" in text and "| 290.0 s | 1,800 MiB | 1,700 MiB |" in text
    assert "| preprocessing 46 px | resizes the cached source pool" in text and "(same process) | |" in text
    assert "| training | `affnas evaluate`, 1 epoch(s) of 6,800 crops, 46 px" in text
    assert "**170 images/s** against `affnas bench-train`'s 200 (median of 3, 180–220): 85% of the bare loop" in text
    assert "**212 images/CPU s** against `affnas bench-train`'s 300" in text
    assert "within 1.5 GiB: **met** — the training process peaked at 1,000 MiB (VmHWM), 536 MiB under." in text
    assert "Not growing over an epoch: **met** — VmRSS from the first quarter of each training epoch to its last: " \
        "epoch 1: +0.0 MiB (902 MiB → 902 MiB, 11 and 11 samples). Over the whole training span" in text
    assert "peaked at 1,800 MiB (VmHWM; RssAnon at most 1,700 MiB in the samples, the rest is file pages: " \
        "libraries and the memory-mapped pools): **over** 1.5 GiB." in text
    assert "| training, cold cache | `affnas evaluate`, 1 epoch in a fresh data directory" in text
    assert "(data ready in 150.0 s) | 200.0 s | 1,400 MiB | 1,200 MiB |" in text
    assert "The first child on a cold cache (it decodes the dataset in the worker's process, then trains) peaked at " \
        "1,400 MiB (VmHWM; RssAnon at most 1,200 MiB" in text and "**within** 1.5 GiB." in text


def test_a_peak_over_the_goal_and_a_growing_series_are_missed():
    record = _record()
    record["training"]["memory"]["peak_kib"] = 1600 * MIB
    record["training"]["memory"]["samples"] = [[t, (900 + 4 * t) * MIB, (700 + 4 * t) * MIB, 200 * MIB]
                                               for t in range(10, 51)]
    text = "\n".join(dataset_rows(record))
    assert "**missed** — the training process peaked at 1,600 MiB (VmHWM), 64 MiB over." in text
    assert "Not growing over an epoch: **missed** — " in text and "epoch 1: +120.0 MiB" in text


def test_a_step_between_flat_epochs_is_shown_apart_from_the_epochs():
    record = _record()
    flat_then_step = [[t / 2, (800 if t < 100 else 910) * MIB, 600 * MIB, 200 * MIB] for t in range(0, 200)]
    record["training"]["memory"]["samples"] = flat_then_step
    record["training"]["epochs"] = [{**record["training"]["epochs"][0], "start_s": 0, "end_s": 49},
                                    {**record["training"]["epochs"][0], "start_s": 51, "end_s": 99}]
    text = "\n".join(dataset_rows(record))
    assert "Not growing over an epoch: **met**" in text
    assert "epoch 1: +0.0 MiB (800 MiB → 800 MiB" in text and "epoch 2: +0.0 MiB (910 MiB → 910 MiB" in text
    assert "between epochs (the validation pass after one): +110.0 MiB after epoch 1" in text


def test_a_record_without_training_says_the_goals_are_not_judged():
    record = copy.deepcopy(_record())
    del record["training"], record["bench_train"]
    assert dataset_rows(record)[-1] == "Goals not judged: no training memory series in this record."


def test_the_source_line_names_the_file_command_commit_load_and_dataset():
    line = dataset_source(_record(), "dataset-20261218-1200.json")
    assert line.startswith("From `benchmarks/results/dataset-20261218-1200.json` "
                           "(`python -m benchmarks.bench_dataset --frames-dir /d`): commit `abcdef0`")
    assert "niceness 19" in line and "10,000 frames of 105 instances (640 × 480, 3.00 GiB on disk)" in line
    assert "3.0, 2.5, 2.0; 3.1, 2.6, 2.1; 3.2, 2.7, 2.2" in line and "finished after 600 s" in line


def test_the_tables_module_fills_the_dataset_marker_from_the_newest_record(tmp_path: Path):
    (tmp_path / "dataset-20261218-1200.json").write_text(json.dumps(_record()))
    generated = tables.tables(tmp_path)
    assert generated["dataset"].startswith("| step | what | time |")
    doc, missing = tables.regenerate("a\n<!-- table:dataset:begin -->\nold\n<!-- table:dataset:end -->\n", generated)
    assert not missing and "\nold\n" not in doc and "**met**" in doc


def test_the_runs_table_has_a_line_per_record_with_its_commit_and_peaks():
    before = _record()
    after = copy.deepcopy(before)
    after["commit"], after["preprocessing"]["memory"]["peak_kib"] = "1234567abc", 400 * MIB
    del after["training_cold"]
    lines = dataset_runs([("dataset-a.json", before), ("dataset-b.json", after)])
    assert len(lines) == 4
    assert lines[2] == ("| `dataset-a.json` | `abcdef0` | 10,000 | 46 px | 300.0 s, 1,800 MiB / 1,700 MiB "
                        "| 1,000 MiB / 700 MiB; +0.0 MiB, +0.0 MiB | 170 (212) | 1,400 MiB / 1,200 MiB |")
    assert lines[3].startswith("| `dataset-b.json` | `1234567` | 10,000 | 46 px | 300.0 s, 400 MiB / 1,700 MiB |")
    assert lines[3].endswith("| 170 (212) | - |")


def test_growth_on_too_few_samples_is_not_judged():
    record = _record()
    record["training"]["memory"]["samples"] = [[t, 900 * MIB, 700 * MIB, 200 * MIB] for t in (10, 50)]
    assert "Not growing over an epoch: **not judged (an epoch has fewer than 5 samples a quarter)**" in "\n".join(
        dataset_rows(record))
