"""The summary `affnas demo` prints and writes: the delivered file (the search's precision) first, fits measured."""

from __future__ import annotations

import httpx

from affnas.demo_report import device_table
from affnas.demo_report import report as summary
from search_space.devices import STM32F746G_DISCO
from search_space.precisions import FP32, INT8
from tests.server.api.helpers import API
from tests.support.finished import finished_search, record_predicted_arena


def _search(api_client, store, tmp_path, predicted_arena_bytes: int | None = None):
    finished = finished_search(store, tmp_path / "artifacts")
    if predicted_arena_bytes is not None:
        record_predicted_arena(store, finished.search_id, predicted_arena_bytes)
    return api_client.get(f"{API}/searches/{finished.search_id}",
                          headers={"Authorization": f"Bearer {finished.team_key}"}).json()


def test_each_final_models_delivered_file_comes_first_then_the_other(api_client, store, tmp_path):
    search = _search(api_client, store, tmp_path)
    rows = [line for line in device_table(search) if line.startswith("| ") and line[2].isdigit()]
    assert [row.split(" | ")[1] for row in rows] == [f"{INT8} (delivered)", FP32] * len(search["runs"])
    for row, precision, run in zip(rows, [INT8, FP32] * 2, [r for r in search["runs"] for _ in (0, 1)], strict=True):
        measured = run["final"]["measured"][precision]
        assert f"| {measured['arena_bytes'] / 1024:.1f} |" in row and row.split(" | ")[5] == "yes"
    assert not any("contradict" in line for line in device_table(search))


def test_the_summary_says_where_a_measurement_contradicts_the_prediction(api_client, store, tmp_path):
    search = _search(api_client, store, tmp_path, predicted_arena_bytes=STM32F746G_DISCO.sram_bytes + 1)
    messages = [run["final"]["deliverable"]["contradictions"][0]["message"] for run in search["runs"]]
    notes = [line for line in device_table(search) if "contradict" in line]
    assert notes == [f"- x{run['multiplier']}: the measured figures contradict the prediction: {message}"
                     for run, message in zip(search["runs"], messages, strict=True)]
    with httpx.Client() as client:
        report = summary(client, search, tmp_path)
    assert "| fits STM32F746 (int8 file, measured) |" in report
    table_i = [line for line in report.splitlines() if line.startswith("| ") and "`" in line]
    assert len(table_i) == len(search["runs"]) and all(" | yes | " in line for line in table_i)  # measured within

