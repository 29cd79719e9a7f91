"""``affnas submit|status|results|cancel|report`` against a live API server (uvicorn in a thread, real HTTP).

The server runs on this test's database (PostgreSQL and SQLite) with the recording
orchestrator: submissions are recorded, never trained. A finished search, with
candidates and final models, is :func:`tests.support.finished.finished_search`.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import httpx
import pytest

from affnas.client_commands import CLASSES, CSV_FIELDS, RESULT_FIELDS, Screen
from core.recipe import DEFAULT_RECIPE
from core.states import SearchStatus
from search_space.devices import DEFAULT_DEVICE, PAPER_MULTIPLIERS
from search_space.precisions import FP32, INT8
from server.main import create_app
from testkit.livehttp import serve_in_thread
from testkit.services import free_port
from testkit.waiting import wait_until
from tests.support.cli import run
from tests.support.finished import Finished, finished_search, record_predicted_arena

API = "/api/v1"




@pytest.fixture
def finished(store, tmp_path) -> Finished:
    return finished_search(store, tmp_path / "artifacts")



def api_get(base: str, key: str, path: str) -> Any:
    response = httpx.get(f"{base}{API}{path}", headers={"Authorization": f"Bearer {key}"}, timeout=10)
    response.raise_for_status()
    return response.json()


def queued_search(base: str, key: str) -> int:
    body = {"dataset": "synthetic", "flops_multipliers": [0.5, 1.0], "generations": 2, "children": 3, "epochs": 1}
    response = httpx.post(f"{base}{API}/searches", json=body, headers={"Authorization": f"Bearer {key}"}, timeout=10)
    assert response.status_code == 201, response.text
    search_id: int = response.json()["id"]
    return search_id


# -- submit --------------------------------------------------------------------------------
def test_submit_prints_the_id_alone_and_the_search_has_the_fields_given(capsys, base, team_key, orchestrator):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                           "--multipliers", "0.25,1", "--generations", "2", "--children", "3", "--epochs", "1",
                           "--seed", "5", "--base-flops", "20000000", "--device", DEFAULT_DEVICE)
    assert (status, err) == (0, "")
    assert re.fullmatch(r"\d+\n", out)
    search = api_get(base, team_key, f"/searches/{int(out)}")
    assert search["status"] == SearchStatus.QUEUED
    assert {k: search[k] for k in ("dataset", "flops_multipliers", "generations", "children", "epochs", "seed",
                                   "base_flops", "device")} == {
        "dataset": "synthetic", "flops_multipliers": [0.25, 1.0], "generations": 2, "children": 3, "epochs": 1,
        "seed": 5, "base_flops": 20_000_000, "device": DEFAULT_DEVICE}
    assert orchestrator.started == [search["id"]]


def test_submit_takes_the_fidelity_and_inheritance(capsys, base, team_key):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                           "--generations", "1", "--children", "4", "--epochs", "8", "--fidelity", "halving",
                           "--eta", "2", "--inherit")
    assert (status, err) == (0, "")
    search = api_get(base, team_key, f"/searches/{int(out)}")
    assert (search["fidelity"], search["eta"], search["rung_epochs"], search["inherit"]) == (
        "halving", 2, [2, 4, 8], True)
    status, _, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                         "--generations", "1", "--children", "4", "--epochs", "8", "--eta", "2")
    assert status == 2 and "eta is a parameter of fidelity 'halving'" in err


def test_submit_leaves_the_fields_left_out_to_the_server(capsys, base, team_key):
    status, out, _ = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                         "--generations", "1", "--children", "1", "--epochs", "1")
    assert status == 0
    search = api_get(base, team_key, f"/searches/{int(out)}")
    assert search["flops_multipliers"] == list(PAPER_MULTIPLIERS)
    assert search["seed"] == DEFAULT_RECIPE.seed


def test_a_field_the_server_refuses_is_named_and_nothing_is_created(capsys, base, team_key, orchestrator):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                           "--multipliers", "0.5,9", "--generations", "1", "--children", "1")
    assert (status, out) == (2, "")
    assert "flops_multipliers.1: Input should be less than or equal to 6 (--multipliers)" in err
    assert "epochs: Field required (--epochs)" in err
    assert "Traceback" not in err
    assert api_get(base, team_key, "/searches")["total"] == 0
    assert orchestrator.started == []


def test_an_unknown_dataset_is_named(capsys, base, team_key):
    status, _, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "nope",
                         "--generations", "1", "--children", "1", "--epochs", "1")
    assert status == 2
    assert "dataset: " in err and "unknown dataset 'nope'" in err


def test_submit_without_a_required_field_names_it_with_its_option(capsys, base, team_key):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--multipliers", "1")
    assert (status, out) == (2, "")
    for name in ("dataset", "generations", "children", "epochs"):  # all at once, in the API's words
        assert f"{name}: Field required (--{name})" in err


def test_submit_takes_an_option_of_every_kind_the_request_has(capsys, base, team_key):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                           "--flops-multipliers", "0.5", "--generations", "2", "--children", "4", "--epochs", "4",
                           "--strategy", "aging", "--population", "8", "--sample-size", "2", "--mutation", "resample",
                           "--penalty", "val_loss", "--batch-size", "32", "--lr", "0.01", "--patience", "2",
                           "--final-epochs", "7", "--measure-on-board", "--no-inherit", "--precision", "fp32",
                           "--constraints", "latency,flash",
                           "--search-space", '{"input_size": {"low": 40, "high": 48}}')
    assert (status, err) == (0, "")
    search = api_get(base, team_key, f"/searches/{int(out)}")
    assert {k: search[k] for k in ("flops_multipliers", "strategy", "population", "sample_size", "mutation", "penalty",
                                   "batch_size", "lr", "patience", "measure_on_board", "inherit", "precision",
                                   "constraints")} == {
        "flops_multipliers": [0.5], "strategy": "aging", "population": 8, "sample_size": 2, "mutation": "resample",
        "penalty": "val_loss", "batch_size": 32, "lr": 0.01, "patience": 2, "measure_on_board": True,
        "inherit": False, "precision": "fp32", "constraints": ["latency", "flash"]}
    assert search["recipe"]["final_epochs"] == 7
    assert (search["search_space"]["input_size"]["low"], search["search_space"]["input_size"]["high"]) == (40, 48)


def test_submit_help_lists_every_field_of_the_servers_document(capsys, base):
    status, out, err = run(capsys, "submit", "--url", base, "--help")  # no key needed
    assert (status, err) == (0, "")
    request = httpx.get(f"{base}/openapi.json", timeout=10).json()["components"]["schemas"]["SearchRequest"]
    flags = {"flops_multipliers": "--multipliers"}
    for name in request["properties"]:
        flag = flags.get(name, "--" + name.replace("_", "-"))
        assert re.search(rf"^  {flag}[ ,\n]", out, re.MULTILINE), name
    flat = " ".join(out.split())  # as argparse wrapped it, unwrapped
    assert "Children (λ) per generation [required; 1–256]" in flat
    assert f"[default: {DEFAULT_DEVICE}]" in flat
    assert "[2–10,000; with --objective pareto or --strategy aging]" in flat  # --population
    assert "[1–20; with --objective pareto]" in flat  # --final-front
    assert "[default: evolution; with --objective threshold]" in flat  # --strategy
    assert "[default: threshold]" in flat  # --objective
    assert "--inherit, --no-inherit" in flat


def test_submit_help_without_a_server_says_where_the_options_come_from(capsys):
    url = f"http://127.0.0.1:{free_port()}"
    status, out, err = run(capsys, "submit", "--url", url, "--help")
    assert status == 2
    assert "--url" in out and "GET /openapi.json" in " ".join(out.split())
    assert "cannot list the search's options" in err and url in err and "Traceback" not in err


@pytest.mark.parametrize(("argv", "message"), [
    (["--multipliers", "abc"], "argument --multipliers/--flops-multipliers: 'abc' is not a number"),
    (["--multipliers", "1,nan"], "argument --multipliers/--flops-multipliers: 'nan' is not a finite number"),
    (["--epochs", "three"], "argument --epochs: 'three' is not an integer"),
    (["--lr", "fast"], "argument --lr: 'fast' is not a number"),
    (["--search-space", "{"], "argument --search-space: not JSON"),
    (["--no-such-option", "1"], "unrecognized arguments: --no-such-option 1"),
    (["--strat", "random"], "unrecognized arguments: --strat random"),  # no abbreviations: a new field adds none
])
def test_a_malformed_option_of_submit_exits_2_naming_it_and_sends_nothing(capsys, base, team_key, orchestrator, argv,
                                                                          message):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic", *argv)
    assert (status, out) == (2, "")
    assert message in err and "Traceback" not in err
    assert orchestrator.started == []


@pytest.mark.parametrize(("argv", "named"), [
    (["results", "1", "--format", "xml"], "--format"),
    (["status", "abc"], "ID"),
    (["status", "0"], "ID"),
    (["status", "1", "--watch", "--interval", "0"], "--interval"),
    (["report", "1"], "-o"),
])
def test_bad_arguments_exit_2_naming_the_argument(capsys, argv, named):
    status, out, err = run(capsys, *argv, "--key", "k")
    assert (status, out) == (2, "")
    assert f"argument {named}" in err or f"arguments are required: {named}" in err
    assert "Traceback" not in err


def test_an_argument_no_command_takes_exits_2(capsys):
    status, out, err = run(capsys, "status", "1", "--key", "k", "--bogus")
    assert (status, out) == (2, "")
    assert "unrecognized arguments: --bogus" in err


# -- status --------------------------------------------------------------------------------
def test_status_shows_each_run_of_a_finished_search(capsys, base, finished):
    status, out, err = run(capsys, "status", str(finished.search_id), "--url", base, "--key", finished.team_key)
    assert (status, err) == (0, "")
    search = api_get(base, finished.team_key, f"/searches/{finished.search_id}")
    assert out.startswith(f"search {finished.search_id}: {SearchStatus.SUCCEEDED} (dataset synthetic")
    assert f"{search['precision']} under {', '.join(search['constraints'])}, " in out.splitlines()[0]
    planned = search["generations"] * search["children"]
    assert f"children [{'#' * 24}] {len(search['runs']) * planned}/{len(search['runs']) * planned}" in out
    for run_ in search["runs"]:
        line = next(line for line in out.splitlines() if line.startswith(f"  run {run_['id']} "))
        assert f"x{run_['multiplier']:g}: {SearchStatus.SUCCEEDED}" in line
        assert f"threshold {run_['flops_threshold'] / 1e6:.2f} MFlops" in line
        assert f"generation {search['generations']} of {search['generations']} [{'#' * 24}] {planned}/{planned}" in line
        best = run_["best"]
        assert f"best: {best['val_accuracy']['mean']:.3f} mean val accuracy (candidate {best['id']})" in out
    assert out.count(f"final training: {SearchStatus.SUCCEEDED}") == len(search["runs"])


def test_status_of_a_queued_search_shows_empty_bars(capsys, base, team_key):
    search_id = queued_search(base, team_key)
    status, out, _ = run(capsys, "status", str(search_id), "--url", base, "--key", team_key)
    assert status == 0
    assert f"search {search_id}: {SearchStatus.QUEUED}" in out
    assert out.count(f"[{'.' * 24}] 0/6") == 2
    assert out.count("best: none yet; final training: not started") == 2


def test_watch_of_a_finished_search_prints_once_and_exits_0(capsys, base, finished):
    status, out, _ = run(capsys, "status", str(finished.search_id), "--watch", "--url", base,
                         "--key", finished.team_key)
    assert status == 0
    assert out.count(f"search {finished.search_id}: ") == 1
    assert "\x1b[" not in out  # not a terminal: plain blocks


def test_watch_prints_a_block_per_poll_until_the_search_ends_and_exits_1_unless_succeeded(capsys, monkeypatch, base,
                                                                                           team_key):
    search_id = queued_search(base, team_key)
    shown: list[Sequence[str]] = []
    show = Screen.show

    def observed_show(screen: Screen, lines: Sequence[str]) -> None:
        show(screen, lines)
        shown.append(lines)

    monkeypatch.setattr(Screen, "show", observed_show)  # the real one, observed

    def cancel_once_a_queued_block_is_shown() -> None:
        wait_until(lambda: shown, "the watch showed no block", timeout_s=30)
        httpx.post(f"{base}{API}/searches/{search_id}/cancel", headers={"Authorization": f"Bearer {team_key}"})

    canceller = threading.Thread(target=cancel_once_a_queued_block_is_shown)
    canceller.start()
    status, out, _ = run(capsys, "status", str(search_id), "--watch", "--interval", "0.1", "--url", base,
                         "--key", team_key)
    canceller.join()
    assert status == 1
    blocks = out.split("\n\n")
    assert len(blocks) >= 2
    assert blocks[0].startswith(f"search {search_id}: {SearchStatus.QUEUED}")
    assert blocks[-1].startswith(f"search {search_id}: {SearchStatus.CANCELLED}")
    assert all(b.startswith(f"search {search_id}: {SearchStatus.QUEUED}") for b in blocks[:-1])


# -- results -------------------------------------------------------------------------------
def expected_rows(search: dict[str, Any]) -> list[dict[str, Any]]:
    """The Table I fields of each run, read from GET /searches/{id}."""
    rows = []
    for run_ in search["runs"]:
        best = run_["best"]
        rows.append({"run": run_["id"], "multiplier": run_["multiplier"], "flops_threshold": run_["flops_threshold"],
                     "genome": best["canonical"], "flops": best["flops"], "params": best["params"],
                     "predicted_latency_s": best["predicted_latency_s"], "peak_ram_bytes": best["peak_ram_bytes"],
                     "flash_bytes": best["flash_bytes"], "fits_device": best["fits_device"],
                     "val_accuracy": best["val_accuracy"],
                     "test_accuracy": run_["final"]["metrics"]["test_accuracy"]})
    return rows


def test_results_json_are_the_best_candidates_of_get_search(capsys, base, finished):
    status, out, _ = run(capsys, "results", str(finished.search_id), "--format", "json", "--url", base,
                         "--key", finished.team_key)
    assert status == 0
    rows = json.loads(out)
    assert [list(row) for row in rows] == [list(RESULT_FIELDS)] * 2
    expected = expected_rows(api_get(base, finished.team_key, f"/searches/{finished.search_id}"))
    assert [{k: row[k] for k in expected[0]} for row in rows] == expected
    assert all(row["final_status"] == SearchStatus.SUCCEEDED for row in rows)


def test_results_csv_has_a_header_and_a_row_per_run(capsys, base, finished):
    status, out, _ = run(capsys, "results", str(finished.search_id), "--format", "csv", "--url", base,
                         "--key", finished.team_key)
    assert status == 0
    reader = csv.DictReader(io.StringIO(out))
    assert tuple(reader.fieldnames or ()) == CSV_FIELDS
    rows = list(reader)
    expected = expected_rows(api_get(base, finished.team_key, f"/searches/{finished.search_id}"))
    assert len(rows) == len(expected) == 2
    for row, want in zip(rows, expected, strict=True):
        assert int(row["run"]) == want["run"] and float(row["multiplier"]) == want["multiplier"]
        assert row["genome"] == want["genome"]
        for name in ("flops_threshold", "flops", "params", "peak_ram_bytes", "flash_bytes"):
            assert int(row[name]) == want[name], name
        assert float(row["predicted_latency_s"]) == want["predicted_latency_s"]
        assert row["fits_device"] == str(want["fits_device"])
        for split in ("val_accuracy", "test_accuracy"):
            assert {c: float(row[f"{split}_{c}"]) for c in CLASSES} == want[split]


def test_results_table_is_aligned_with_a_row_per_run(capsys, base, finished):
    status, out, _ = run(capsys, "results", str(finished.search_id), "--url", base, "--key", finished.team_key)
    assert status == 0
    judged_by, header, *lines = out.splitlines()
    search = api_get(base, finished.team_key, f"/searches/{finished.search_id}")
    assert judged_by == (f"search {finished.search_id} on {search['device']}: {search['precision']}, constraints "
                         + ", ".join(search["constraints"]))
    expected = expected_rows(search)
    assert len(lines) == len(expected)
    column = header.index("genome")
    for line, want in zip(lines, expected, strict=True):
        assert line[column:] == want["genome"]
        assert f"{want['flops'] / 1e6:.3f}" in line
        assert f"{want['val_accuracy']['mean']:.3f}" in line and f"{want['test_accuracy']['mean']:.3f}" in line


def test_results_lead_with_the_delivered_file_then_the_other(capsys, base, finished):
    search = api_get(base, finished.team_key, f"/searches/{finished.search_id}")
    status, out, _ = run(capsys, "results", str(finished.search_id), "--format", "json", "--url", base,
                         "--key", finished.team_key)
    assert status == 0
    for row, run_ in zip(json.loads(out), search["runs"], strict=True):
        final = run_["final"]
        assert (row["precision"], row["other_precision"]) == (search["precision"], FP32) == (INT8, FP32)
        for prefix, precision in (("delivered", INT8), ("other", FP32)):
            measured = final["measured"][precision]
            assert (row[f"{prefix}_arena_bytes"], row[f"{prefix}_flash_bytes"], row[f"{prefix}_fits_device"]) == (
                measured["arena_bytes"], measured["flash_bytes"], final["fits_device"][precision])
            assert row[f"{prefix}_test_accuracy"] == final["metrics"]["tflite"][precision]["test_accuracy"]
        assert row["delivered_fits_device"] == final["deliverable"]["fits_device"] is True
        assert row["contradictions"] is None
    status, out, _ = run(capsys, "results", str(finished.search_id), "--url", base, "--key", finished.team_key)
    _judged_by, header, *lines = out.splitlines()  # the table's first line is the search's precision and constraints
    assert header.index("delivered .tflite") < header.index("other .tflite") < header.index("genome")
    for line, run_ in zip(lines, search["runs"], strict=True):
        measured = run_["final"]["measured"]
        delivered, other = (f"{p} {measured[p]['arena_bytes'] / 1024:.1f}/{measured[p]['flash_bytes'] / 1024:.1f}"
                            for p in (INT8, FP32))
        assert line.index(delivered) < line.index(other)


def test_results_say_where_a_measurement_contradicts_the_prediction(capsys, base, finished, store):
    sram = api_get(base, finished.team_key, f"/searches/{finished.search_id}")["device_profile"]["sram_bytes"]
    run_ids = record_predicted_arena(store, finished.search_id, sram + 1)
    search = api_get(base, finished.team_key, f"/searches/{finished.search_id}")
    messages = [run_["final"]["deliverable"]["contradictions"][0]["message"] for run_ in search["runs"]]
    status, out, _ = run(capsys, "results", str(finished.search_id), "--format", "json", "--url", base,
                         "--key", finished.team_key)
    assert status == 0 and [row["contradictions"] for row in json.loads(out)] == messages
    status, out, _ = run(capsys, "results", str(finished.search_id), "--url", base, "--key", finished.team_key)
    assert out.splitlines()[-2:] == [
        f"run {run_id}: the measured figures contradict the prediction: {message}"
        for run_id, message in zip(run_ids, messages, strict=True)]


def test_results_of_a_search_without_a_best_yet(capsys, base, team_key):
    search_id = queued_search(base, team_key)
    status, out, _ = run(capsys, "results", str(search_id), "--format", "json", "--url", base, "--key", team_key)
    assert status == 0
    rows = json.loads(out)
    assert [(r["genome"], r["val_accuracy"], r["test_accuracy"]) for r in rows] == [(None, None, None)] * 2
    status, out, _ = run(capsys, "results", str(search_id), "--url", base, "--key", team_key)
    assert status == 0 and out.count(f"(no result: run {SearchStatus.QUEUED})") == 2


# -- cancel --------------------------------------------------------------------------------
def test_cancel_of_a_queued_search_turns_it_cancelled(capsys, base, team_key):
    search_id = queued_search(base, team_key)
    status, out, _ = run(capsys, "cancel", str(search_id), "--url", base, "--key", team_key)
    assert (status, out) == (0, f"search {search_id}: {SearchStatus.CANCELLED}\n")
    assert api_get(base, team_key, f"/searches/{search_id}")["status"] == SearchStatus.CANCELLED
    status, _, err = run(capsys, "cancel", str(search_id), "--url", base, "--key", team_key)
    assert status == 2 and "has already finished" in err


# -- report --------------------------------------------------------------------------------
def test_report_is_written_whole_and_reaches_only_for_its_server(capsys, base, finished, tmp_path):
    target = tmp_path / "out" / "report.html"
    target.parent.mkdir()
    target.write_text("an older report")
    status, out, _ = run(capsys, "report", str(finished.search_id), "-o", str(target), "--url", base,
                         "--key", finished.team_key)
    assert (status, out) == (0, f"{target}\n")
    html = target.read_text(encoding="utf-8")
    assert "<html" in html and "plotly.js v" in html
    urls = re.findall(r"https?://[^\s\"'<>)\\]+", html)
    assert [u for u in urls if not u.startswith(base + "/") and u != base] == []
    assert [p.name for p in target.parent.iterdir()] == ["report.html"]  # no temporary file left


def test_report_into_a_missing_directory_exits_2(capsys, base, finished, tmp_path):
    status, _, err = run(capsys, "report", str(finished.search_id), "-o", str(tmp_path / "nowhere" / "r.html"),
                         "--url", base, "--key", finished.team_key)
    assert status == 2 and "does not exist" in err


# -- keys, teams, servers --------------------------------------------------------------------
def test_a_wrong_key_exits_2(capsys, base, finished):
    status, _, err = run(capsys, "status", str(finished.search_id), "--url", base, "--key", "not-a-key")
    assert status == 2
    assert "the API key was refused" in err


def test_a_missing_key_exits_2_naming_both_ways_to_give_one(capsys, base):
    status, _, err = run(capsys, "status", "1", "--url", base)
    assert status == 2
    assert "--key" in err and "AFFNAS_KEY" in err


def test_another_teams_search_is_not_found(capsys, base, finished, team_key):
    for argv in (["status", str(finished.search_id)], ["results", str(finished.search_id)],
                 ["cancel", str(finished.search_id)], ["report", str(finished.search_id), "-o", os.devnull]):
        status, out, err = run(capsys, *argv, "--url", base, "--key", team_key)
        assert (status, out) == (2, ""), argv
        assert f"search {finished.search_id} not found (or it belongs to another team)" in err


def test_an_unreachable_server_is_named(capsys, team_key):
    url = f"http://127.0.0.1:{free_port()}"
    status, _, err = run(capsys, "status", "1", "--url", url, "--key", team_key)
    assert status == 2
    assert url in err and "Traceback" not in err


def test_a_server_without_its_database_exits_1_with_the_servers_detail(capsys, settings, orchestrator, team_key):
    down = settings.model_copy(update={"database_url": "postgresql+psycopg://postgres@127.0.0.1:1/none"})
    with serve_in_thread(create_app(down, orchestrator=orchestrator)) as url:
        status, _, err = run(capsys, "status", "1", "--url", url, "--key", team_key)
    assert status == 1
    assert "503" in err and "the database or the queue is unreachable" in err


def test_the_environment_gives_the_url_and_key(capsys, monkeypatch, base, finished):
    monkeypatch.setenv("AFFNAS_URL", base + "/")
    monkeypatch.setenv("AFFNAS_KEY", finished.team_key)
    status, out, _ = run(capsys, "status", str(finished.search_id))
    assert status == 0 and out.startswith(f"search {finished.search_id}: ")
    status, _, err = run(capsys, "status", str(finished.search_id), "--key", "not-a-key")
    assert status == 2 and "the API key was refused" in err  # the option wins over the environment


def affnas_command() -> list[str]:
    script = Path(sys.executable).with_name("affnas")
    return [str(script)] if script.exists() else [sys.executable, "-m", "affnas"]


def test_the_console_script_submits_and_follows_a_search_as_a_script_would(base, team_key, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("AFFNAS_")}
    env |= {"AFFNAS_URL": base, "AFFNAS_KEY": team_key}

    def affnas(*argv: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*affnas_command(), *argv], env=env, cwd=tmp_path, capture_output=True, text=True,
                              timeout=60)

    submitted = affnas("submit", "--dataset", "synthetic", "--multipliers", "0.5,1", "--generations", "1",
                       "--children", "2", "--epochs", "1")
    assert submitted.returncode == 0, submitted.stderr
    search_id = submitted.stdout.strip()
    assert submitted.stdout == f"{search_id}\n" and search_id.isdigit()
    shown = affnas("status", search_id)
    assert shown.returncode == 0 and shown.stdout.startswith(f"search {search_id}: {SearchStatus.QUEUED}")
    refused = affnas("submit", "--dataset", "synthetic", "--multipliers", "9")
    assert refused.returncode == 2 and "flops_multipliers.0" in refused.stderr and "Traceback" not in refused.stderr
    del env["AFFNAS_KEY"]
    keyless = affnas("status", search_id)
    assert keyless.returncode == 2 and "AFFNAS_KEY" in keyless.stderr
