"""The scale benchmark: each measurement run small against real PostgreSQL, Redis (and, for two of them, a real
``affnas serve`` with ``affnas worker`` processes), its record, and the tables made from it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from benchmarks import bench_scale, tables
from benchmarks.scale_rows import rows_per_search
from benchmarks.table_scale import scale_tables


def _run(tmp_path: Path, *args: str) -> dict[str, Any]:
    out = tmp_path / "scale-test.json"
    assert bench_scale.main([*args, "--out", str(out)]) == 0
    record: dict[str, Any] = json.loads(out.read_text())
    assert record["finished"] and record["benchmark"] == "scale" and record["commit"]
    return record


def test_redis_and_planner_measure_on_the_real_stores_and_make_their_tables(tmp_path: Path) -> None:
    record = _run(tmp_path, "--only", "redis", "--jobs", "50", "--only", "planner", "--searches", "2",
                  "--passes", "2", "--finishes", "2")
    redis, planner = record["results"]["redis"], record["results"]["planner/2"]
    assert redis["keys_in_db"] >= 50 and 100 < redis["bytes_per_job"] < 10_000
    assert planner["candidates_by_status"] == {"queued": 24, "running": 8}  # 2 × (2 runs × 8), a quarter claimed
    assert planner["reconciler_pass"]["n"] == 2 and planner["reconciler_pass"]["passes_that_changed_something"] == 0
    assert planner["planner_finish"]["n"] == 2 and planner["planner_finish"]["median_ms"] > 0
    made = scale_tables([("scale-test.json", record)])
    assert set(made) == {"scale-redis", "scale-planner"}
    assert "| 2 | 24 / 8 |" in made["scale-planner"]


@pytest.mark.slow
def test_reads_load_rows_and_time_every_route_against_affnas_serve(tmp_path: Path) -> None:
    record = _run(tmp_path, "--only", "reads", "--rows", "2000", "--read-searches", "4", "--requests", "2")
    reads = record["results"]["reads"]
    assert reads["load"]["candidates"] == 2000 and reads["load"]["rows_per_search"] == {"big": 200, "others": 600}
    assert all(r["n"] == 2 and r["body_bytes"] > 0 for r in reads["routes"].values())
    assert any("Index" in line for line in reads["explain"]["page_ids"])
    assert "scatter data (`/columns`), big search" in scale_tables([("scale-test.json", record)])["scale-reads"]


@pytest.mark.slow
def test_throughput_with_one_simulated_worker_records_simulated_results(tmp_path: Path) -> None:
    record = _run(tmp_path, "--only", "throughput", "--workers", "1", "--measure-s", "4", "--warmup-s", "1",
                  "--child-s", "0.5")
    result = record["results"]["throughput/1"]
    assert result["results_in_window"] >= 1 and result["all_simulated"]
    assert 0 < result["utilisation"] <= 1.0
    assert result["memory"]["workers_measured"] == 1


def test_rows_are_spread_with_one_big_search() -> None:
    assert rows_per_search(1000, 4, 0.4) == [400, 200, 200, 200]
    assert rows_per_search(10, 3, 0.0) == [0, 5, 5]
    assert rows_per_search(7, 1, 0.5) == [7]
    assert sum(rows_per_search(1_000_000, 1000, 0.1)) == 1_000_000


@pytest.mark.parametrize("argv", [["--workers", "0"], ["--searches", "1,x"], ["--measure-s", "0"],
                                  ["--big-share", "1"], ["--only", "nothing"]])
def test_bad_options_exit_2_naming_the_option(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        bench_scale.main(argv)
    assert exit_info.value.code == 2
    assert argv[0].lstrip("-").split("-")[0] in capsys.readouterr().err


def test_the_committed_scale_records_give_the_tables_in_benchmarks_md() -> None:
    made = tables.tables(tables.DEFAULT_RESULTS)
    doc = tables.DEFAULT_DOC.read_text(encoding="utf-8")
    for name in ("scale-throughput", "scale-planner", "scale-reads", "scale-redis"):
        assert f"<!-- table:{name}:begin -->\n{made[name]}\n<!-- table:{name}:end -->" in doc
