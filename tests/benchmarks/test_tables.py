"""`python -m benchmarks.tables` makes BENCHMARKS.md's tables from the raw results; `--check` catches a stale one."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from benchmarks import tables

DOC = """# Benchmarks

Prose before, kept as it is.

<!-- table:strategies:begin -->
| a hand-typed table |
<!-- table:strategies:end -->

Prose between.

<!-- table:demo-tflite:begin -->
<!-- table:demo-tflite:end -->
"""


def _run(multiplier: float, test_mean: float, penalty: float, curve: list[list[Any]]) -> dict[str, Any]:
    acc = {"background": 0.9, "grasp": test_mean / 2, "dont_grasp": 0.5, "mean": test_mean}
    return {"multiplier": multiplier, "budget": {"spent": 9000, "reused": 1000, "total": 10000}, "curve": curve,
            "best": "i32_h4/e8_k3_s2_hs_f8", "best_mflops": 1.5, "search_penalty": penalty, "search_val": acc,
            "best_training": {"own": 4000, "inherited": 2000}, "retrained": {"test_accuracy": acc, "val_accuracy": acc}}


def _strategies() -> dict[str, Any]:
    searches = []
    for seed in (0, 1):
        searches.append({"config": "evolution/step", "seed": seed, "runs": [
            _run(m, 0.5, 0.5, [[5000, 0.6], [10000, 0.5]]) for m in (0.5, 2.0)]})
        searches.append({"config": "random", "seed": seed, "runs": [
            _run(m, 0.6 + 0.2 * seed, 0.4, [[1000, 0.6], [2000 + 2000 * seed, 0.45]]) for m in (0.5, 2.0)]})
    return {"benchmark": "strategies", "command": ["python", "-m", "benchmarks.bench_strategies", "--seeds", "2"],
            "commit": "0123456789abcdef", "finished": False, "wall_s": 1234.0,
            "machine": {"cpus": 2, "platform": "Linux", "python": "3.11", "load_average_at_start": [1.0, 2.0, 3.0]},
            "settings": {"seeds": 2, "multipliers": [0.5, 2.0],
                         "configs": ["evolution/step", "random", "aging/resample"]},
            "searches": searches}


def _demo() -> dict[str, Any]:
    acc = {"background": 0.94, "grasp": 0.46, "dont_grasp": 0.75, "mean": 0.72}
    tflite = {"status": "exported", "measured": {"fp32": {"arena_bytes": 400 * 1024, "flash_bytes": 50 * 1024},
                                                 "int8": {"arena_bytes": 100 * 1024, "flash_bytes": 40 * 1024}},
              "predicted": {"fp32_arena_bytes": 400 * 1024, "int8_arena_bytes": 100 * 1024},
              "fp32": {"test_accuracy": acc}, "int8": {"test_accuracy": acc}}
    return {"benchmark": "demo", "commit": "fedcba9876543210", "exit_status": 0, "total_s": 400.0, "note": "",
            "machine": {"load_average": [0.5], "load_average_after": [2.0]},
            "phases": {"setup_s": 90.0, "search_s": 150.0, "finals_s": 120.0, "exit_s": 3.0},
            "search": {"sram_bytes": 320 * 1024, "device_flash_bytes": 1024 * 1024},
            "runs": [{"multiplier": 1.0, "best": "i32_h4", "generation": 5, "flops": 4_330_000,
                      "peak_ram_bytes": 1024 * 1024, "epochs_run": 15, "best_epoch": 14, "test_accuracy": acc,
                      "tflite": tflite}]}


def _genome_figures(genome: str, fp32: tuple[int, int], int8: tuple[int, int], params: int) -> dict[str, Any]:
    """One genome of a bench_tflm record: (measured, predicted) file bytes per precision."""
    def figures(measured: int, predicted: int) -> dict[str, Any]:
        return {"measured": {"tflite_bytes": measured, "arena": 1, "head": 1, "tail": 0},
                "predicted": {"tflite_bytes": predicted, "arena": 1, "head": 1, "tail": 0}}
    return {"genome": genome, "params": params, "flash_bytes": 4 * params, "fp32": figures(*fp32),
            "int8": figures(*int8)}


def _tflm() -> dict[str, Any]:
    return {"benchmark": "tflm", "command": ["python", "benchmarks/bench_tflm.py", "--genomes", "2", "--results"],
            "commit": "abcdef0123456789", "machine": {"cpus": 2, "platform": "Linux", "python": "3.11",
                                                      "load_average_at_start": [1.0, 2.0, 3.0]},
            "summary": {"failures": [{"genome": "i32_h4/x", "error": "RuntimeError"}], "seconds": {"wall_total": 99.0}},
            "genomes": [_genome_figures("i32_h4/a", (10_000, 10_100), (5_000, 5_000), 2_400),
                        _genome_figures("i32_h4/b", (20_000, 19_800), (8_000, 8_240), 4_900)]}


def test_the_tflite_size_table_is_each_predictor_against_the_files(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "tflm-20260101-0000.json").write_text(json.dumps(_tflm()))
    text = tables.tables(results)["tflite-size"]
    # fp32: 10,000 / 10,100 and 20,000 / 19,800 (median 1.0001); errors 1 % and 1 %
    assert "| **fp32 `.tflite` / `predicted_tflite_bytes(…, \"fp32\")`** | 2 | 1.0001 | 0.9901 | 1.0101 | 1.00% " \
           "| 1.00% | 100% |" in text
    # int8: exact, then 8,240 predicted for 8,000 (3 %): half within the 2 % goal
    assert "| **int8 `.tflite` / `predicted_tflite_bytes(…, \"int8\")`** | 2 | 0.9854 | 0.9709 | 1.0000 | 1.50% " \
           "| 3.00% | 50% |" in text
    assert "int8 `i32_h4/b` (8,000 bytes measured, 8,240 predicted)" in text
    assert "2 genomes converted and measured, 1 failed" in text and "`abcdef0`" in text


def _results(tmp_path: Path) -> Path:
    results = tmp_path / "results"
    results.mkdir()
    (results / "strategies-20260101-0000.json").write_text(json.dumps({"stale": True}))  # an older file: not read
    (results / "strategies-20260102-0000.json").write_text(json.dumps(_strategies()))
    (results / "demo-20260102-0000.json").write_text(json.dumps(_demo()))
    return results


def test_the_strategies_table_is_the_newest_results_mean_and_sd_over_seeds(tmp_path):
    text = tables.tables(_results(tmp_path))["strategies"]
    rows = [line for line in text.splitlines() if line.startswith("| `random` | 0.5 ")]
    # random's test means 0.6 and 0.8: mean 0.700, sample sd 0.141; it reaches the default's 0.5 at 2,000 and 4,000
    assert rows == ["| `random` | 0.5 | 2 | 0.700 ± 0.141 | 0.350 ± 0.071 | 0.700 ± 0.141 | 0.700 ± 0.141 | 10,000 "
                    "| 4,000 + 2,000 | 1.50 ± 0.00 | 2/2 at 3,000 |"]
    assert "`aging/resample`" not in text  # no results for it: no row, and the source line says how many ran
    assert "4 of these 6 searches done" in text and "had not finished" in text and "`0123456`" in text


def test_the_tables_show_the_multipliers_and_configurations_the_record_ran_not_todays_code(tmp_path):
    record = _strategies()
    record["settings"] |= {"multipliers": [2.0], "configs": ["evolution/step", "random", "future/config"]}
    record["searches"].append({"config": "future/config", "seed": 0, "runs": [_run(2.0, 0.55, 0.5, [[1, 0.5]])]})
    results = tmp_path / "results"
    results.mkdir()
    (results / "strategies-20260102-0000.json").write_text(json.dumps(record))
    generated = tables.tables(results)
    assert not [line for line in generated["strategies"].splitlines() if " | 0.5 | " in line]
    assert [line for line in generated["strategies"].splitlines() if line.startswith("| `random` | 2 ")]
    assert "| `future/config` | 2 | 1 | 0.550 |" in generated["halving"]


def test_the_demo_tflite_table_says_what_fits_the_device(tmp_path):
    text = tables.tables(_results(tmp_path))["demo-tflite"]
    assert "| ×1 (4.33 MFlops) | fp32 | 400.0 KiB | 400.0 KiB | 50.0 KiB | no | 0.940 / 0.460 / 0.750 / 0.720 |" in text
    assert "| ×1 | int8 | 100.0 KiB | 100.0 KiB | 40.0 KiB | yes |" in text


def _fit_run(multiplier: float, arena: int | None, fits: bool | None, trained: int = 6, over: int = 0,
             contradictions: int = 0) -> dict[str, Any]:
    """A run of a bench_fit record whose deliverable's measured arena is ``arena`` (``None``: not measured)."""
    deliverable = {"precision": "int8", "fits_device": fits, "arena_bytes": arena,
                   "flash_bytes": None if arena is None else 50_000, "predicted_arena_bytes": 300_000,
                   "predicted_tflite_bytes": 50_000,
                   "contradictions": [{"constraint": "sram"}] * contradictions if arena is not None else []}
    return {"multiplier": multiplier, "best": f"i32_h4/x{multiplier:g}", "best_mflops": 10.04 * multiplier,
            "trained": trained,
            "trained_over_device": over, "final": {"deliverable": deliverable}}


def _fit() -> dict[str, Any]:
    searches = []
    for seed in (0, 1):
        searches.append({"seed": seed, "precision": "int8", "constraints": "default",
                         "device": {"name": "STM32F746G-DISCO", "sram_bytes": 327_680, "flash_bytes": 1_048_576},
                         "runs": [_fit_run(1.0, 100_000 + seed * 1024, True), _fit_run(4.0, 300_000, True)]})
        searches.append({"seed": seed, "precision": "int8", "constraints": "latency",
                         "device": {"name": "STM32F746G-DISCO", "sram_bytes": 327_680, "flash_bytes": 1_048_576},
                         "runs": [_fit_run(1.0, 200_000, True, over=1),
                                  _fit_run(4.0, 400_000, False, over=3, contradictions=1) if seed == 0
                                  else _fit_run(4.0, None, None, over=2)]})
    return {"benchmark": "fit", "command": ["python", "-m", "benchmarks.bench_fit", "--seeds", "2"],
            "commit": "0a1b2c3d4e5f6789", "finished": True, "wall_s": 4321.0,
            "machine": {"cpus": 2, "platform": "Linux", "python": "3.11", "load_average_at_start": [1.0, 2.0, 3.0]},
            "settings": {"seeds": 2, "precisions": ["int8"], "multipliers": [1.0, 4.0],
                         "constraints": {"default": ["latency", "sram", "flash"], "latency": ["latency"]}},
            "searches": searches}


def test_the_fit_table_counts_the_finals_that_fit_on_their_measured_figures(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "fit-20260101-0000.json").write_text(json.dumps(_fit()))
    text = tables.tables(results)["fit"]
    rows = [line for line in text.splitlines() if line.startswith("| int8 ")]
    assert rows == [
        "| int8 | `default` | 1 | 2 | **2/2 (100%)** | 97.7–98.7 KiB | 48.8 KiB | 0/12 | 0 |",
        "| int8 | `default` | 4 | 2 | **2/2 (100%)** | 293.0 KiB | 48.8 KiB | 0/12 | 0 |",
        "| int8 | `default` | all | 2 | **4/4 (100%)** | 97.7–293.0 KiB | 48.8 KiB | 0/24 | 0 |",
        "| int8 | `latency` | 1 | 2 | **2/2 (100%)** | 195.3 KiB | 48.8 KiB | 2/12 | 0 |",
        # seed 1's ×4 final was not measured: it is not known to fit, and counts against the share
        "| int8 | `latency` | 4 | 2 | **0/2 (0%)** | 390.6 KiB | 48.8 KiB | 5/12 | 1 |",
        "| int8 | `latency` | all | 2 | **2/4 (50%)** | 195.3–390.6 KiB | 48.8 KiB | 7/24 | 1 |",
    ]
    assert ("Final models that do not fit on the STM32F746G-DISCO (327,680 bytes of SRAM, 1,048,576 of flash): "
            "int8 `latency` seed 0 ×4 (40.2 MFlops: arena 400,000 bytes, predicted 300,000; `.tflite` 50,000 bytes, "
            "predicted 50,000); int8 `latency` seed 1 ×4 (40.2 MFlops: not measured).") in text
    assert "`benchmarks.bench_fit --seeds 2`" in text and "4 of 4 searches done; the run finished after 4,321 s" in text


def test_only_the_marked_tables_change_and_check_fails_until_they_are_written(tmp_path):
    results, doc = _results(tmp_path), tmp_path / "BENCHMARKS.md"
    doc.write_text(DOC)
    args = ["--doc", str(doc), "--results", str(results)]
    assert tables.main([*args, "--check"]) == 1
    assert doc.read_text() == DOC  # --check writes nothing
    assert tables.main(args) == 0
    new = doc.read_text()
    assert "hand-typed" not in new and "| `random` | 2 | 2 |" in new and "| ×1 | int8 |" in new
    assert new.startswith("# Benchmarks\n\nProse before, kept as it is.\n\n<!-- table:strategies:begin -->\n")
    assert "<!-- table:strategies:end -->\n\nProse between.\n\n<!-- table:demo-tflite:begin -->\n" in new
    assert tables.main([*args, "--check"]) == 0
    doc.write_text(new.replace("0.700 ± 0.141", "0.750 ± 0.100", 1))  # a figure typed by hand
    assert tables.main([*args, "--check"]) == 1


def test_a_marked_table_without_results_fails(tmp_path):
    doc = tmp_path / "BENCHMARKS.md"
    doc.write_text(DOC)
    empty = tmp_path / "none"
    empty.mkdir()
    assert tables.main(["--doc", str(doc), "--results", str(empty)]) == 1



def test_the_committed_benchmarks_md_is_what_the_committed_results_give():
    marked = {m["name"] for m in tables.MARKER.finditer(tables.DEFAULT_DOC.read_text(encoding="utf-8"))}
    assert marked == {"strategies", "halving", "demo-runs", "demo-tflite", "demo-times", "tflite-size", "fit",
                      "pareto", "proxies", "cost", "dataset", "dataset-runs", "scale-throughput", "scale-planner",
                      "scale-reads", "scale-redis"}
    assert tables.main(["--check"]) == 0
