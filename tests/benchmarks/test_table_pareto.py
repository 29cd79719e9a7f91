"""BENCHMARKS.md's pareto table from a hand-made ``bench_pareto`` record."""

from __future__ import annotations

import json
from typing import Any

from benchmarks import tables
from benchmarks.table_pareto import pareto_rows

SPACE = {"ideal": [0.0, 0.0, 0.0], "reference": [1.0, 1.0, 100.0]}


def _search(kind: str, seed: int, test_error: float, reused: int = 0) -> dict[str, Any]:
    network = {"test_error": test_error, "val_error": 0.5, "predicted_latency_s": 0.5, "predicted_arena_bytes": 50}
    return {"kind": kind, "seed": seed, "space": SPACE, "networks": [network],
            "front": {"trained": 9, "front": 4, "retrained": 4} if kind == "pareto" else None,
            "budget": {"spent": 1000 - reused, "reused": reused, "total": 1000, "planned": 1000}}


def _record(searches: list[dict[str, Any]]) -> dict[str, Any]:
    return {"benchmark": "pareto", "command": ["python", "-m", "benchmarks.bench_pareto", "--seeds", "3"],
            "commit": "abcdef1234", "machine": {"cpus": 2, "platform": "Linux", "python": "3.11",
                                                "load_average_at_start": [1.0, 1.0, 1.0]},
            "settings": {"seeds": 3}, "finished": False, "wall_s": 60.0, "searches": searches}


def test_a_row_per_seed_with_both_searches_then_the_mean_and_the_goal_count():
    record = _record([_search("threshold", 0, 0.6, reused=200), _search("pareto", 0, 0.5),
                      _search("threshold", 1, 0.5), _search("pareto", 1, 0.6), _search("threshold", 2, 0.5)])
    lines = pareto_rows(record)
    rows = [line for line in lines if line.startswith("| ")][1:]
    assert rows[0].startswith("| 0 | 1,000 (200 reused) | 1,000 | 1 (4) | 0.125 | 0.100 | +0.025 | 1/1 |")
    assert rows[1].startswith("| 1 | 1,000 | 1,000 | 1 (4) | 0.100 | 0.125 | -0.025 | 0/1 |")
    assert rows[2].startswith("| mean ± sd (2 seeds) | | | | 0.113 ± 0.018 | 0.113 ± 0.018 | 0.000 ± 0.035 |")
    assert lines[-1] == "HV pareto ≥ HV threshold (test) in 1 of 2 seeds."


def test_the_table_comes_from_the_newest_pareto_results_and_says_how_much_ran(tmp_path):
    (tmp_path / "pareto-20260101-0000.json").write_text(json.dumps(_record([])))
    (tmp_path / "pareto-20260102-0000.json").write_text(json.dumps(_record([
        _search("threshold", 0, 0.6), _search("pareto", 0, 0.5)])))
    text = tables.tables(tmp_path)["pareto"]
    assert "| 0 | 1,000 | 1,000 |" in text
    assert "pareto-20260102-0000.json" in text and "2 of 6 searches done" in text and "had not finished" in text
