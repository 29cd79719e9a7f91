"""What a benchmark's results file records of its run, and that it is written whole and JSON-safe."""

from __future__ import annotations

import json

from benchmarks import records


def test_results_are_written_whole_and_json_safe(tmp_path):
    path = tmp_path / "results" / "strategies-x.json"
    records.write_results(path, {"best": float("inf"), "curve": [[1, float("nan")]]})
    assert json.loads(path.read_text()) == {"best": None, "curve": [[1, None]]}
    assert [p.name for p in path.parent.iterdir()] == ["strategies-x.json"]


def test_provenance_names_the_benchmark_and_the_command_that_ran(monkeypatch):
    monkeypatch.setattr("sys.argv", ["bench", "--seeds", "2"])
    record = records.provenance("fit", ["python", "-m", "benchmarks.bench_fit"])
    assert record["benchmark"] == "fit"
    assert record["command"] == ["python", "-m", "benchmarks.bench_fit", "--seeds", "2"]
    assert len(record["commit"]) == 40 and record["machine"]["cpus"]
