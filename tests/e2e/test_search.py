"""End-to-end: real PostgreSQL, Redis, API and worker processes run searches.

Every test checks the same invariants at the end (:func:`tests.e2e.checks.assert_consistent`).
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import onnx as onnx_lib
import pytest
from prometheus_client.parser import text_string_to_metric_families

from testkit.stack import SMALL_SEARCH, Stack
from testkit.waiting import wait_until
from tests.e2e.checks import assert_consistent, db_rows, wait_for_progress, wait_for_running

pytestmark = pytest.mark.slow

FAULTY_WORKER = Path(__file__).with_name("faulty_worker.py")


def test_two_threshold_search_completes_with_two_workers(stack: Stack) -> None:
    stack.start_worker("w1")
    stack.start_worker("w2")
    stack.wait_workers({"w1", "w2"})
    submitted = stack.submit()
    assert submitted["status"] == "queued"
    search = stack.wait(submitted["id"])
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=SMALL_SEARCH["children"],
                                   generations=SMALL_SEARCH["generations"])
    assert {c["worker"] for c in candidates if c["status"] == "succeeded"} == {"w1", "w2"}
    for run in search["runs"]:
        final = run["final"]
        assert final["status"] == "succeeded", final
        assert set(final["metrics"]["test_accuracy"]) >= {"background", "grasp", "dont_grasp", "mean"}
        with stack.client as c:
            onnx = c.get(f"/searches/{search['id']}/runs/{run['id']}/model.onnx")
        assert onnx.status_code == 200
        graph = onnx_lib.load_model_from_string(onnx.content).graph
        dims = [d.dim_value for d in graph.input[0].type.tensor_type.shape.dim]
        assert dims[1:] == [3, run["best"]["genome"]["input_size"], run["best"]["genome"]["input_size"]]
        assert_tflite_files_are_measured(stack, run)
    assert_metrics_match_the_database(stack)
    assert_logs_are_json_lines_with_ids(stack, search["id"], candidates)


def test_under_the_default_constraints_every_final_model_fits_its_device_on_the_measured_figures(stack: Stack) -> None:
    """Issue 22's acceptance: default constraints and precision, thresholds ×1 and ×4, each run's final model
    exported and measured by TFLM; the deliverable (the int8 file) fits the board on those measured figures.

    Random samples, so that the ×4 run reaches networks whose int8 arena is over the board's SRAM
    (under ``["latency"]`` alone this seed's ×4 run trains one): the sram constraint has something to keep out.
    """
    stack.start_worker("w1")
    stack.start_worker("w2")
    stack.wait_workers({"w1", "w2"})
    submitted = stack.submit(flops_multipliers=[1.0, 4.0], strategy="random")
    assert (submitted["precision"], submitted["constraints"]) == ("int8", ["latency", "sram", "flash"])
    search = stack.wait(submitted["id"], timeout_s=600)  # converting and running ×4's network takes minutes
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=SMALL_SEARCH["children"],
                                   generations=SMALL_SEARCH["generations"])
    device = search["device_profile"]
    trained = [c for c in candidates if c["slot"] is not None]
    assert trained and all(c["fits_device"] for c in trained), [c for c in trained if not c["fits_device"]]
    for run in search["runs"]:
        final = run["final"]
        assert final["status"] == "succeeded", final
        assert_tflite_files_are_measured(stack, run)  # the measured figures are TFLM's for the served files
        deliverable = final["deliverable"]
        assert (deliverable["precision"], deliverable["artifact"]) == ("int8", "tflite_int8")
        assert deliverable["fits_device"] is True, deliverable
        assert deliverable["arena_bytes"] <= device["sram_bytes"], deliverable
        assert deliverable["flash_bytes"] <= device["flash_bytes"], deliverable
        assert deliverable["contradictions"] == [], deliverable


def assert_tflite_files_are_measured(stack: Stack, run: dict) -> None:
    """The worker's TFLite files are served, and ``final.measured`` is TFLM's arena and each file's size."""
    from search_space.arena import predicted_arena_bytes
    from search_space.genome import Genome
    from worker.tflite import run_tflm

    final = run["final"]
    assert final["tflite_status"] == "exported", final.get("tflite_error")
    genome = Genome.from_dict(run["best"]["genome"])
    x = np.zeros((1, 3, genome.input_size, genome.input_size), np.float32)
    for precision, kind in (("fp32", "tflite"), ("int8", "tflite_int8")):
        with stack.client as c:
            content = c.get(final["artifacts"][kind].removeprefix("/api/v1")).content
        measured = final["measured"][precision]
        assert measured["flash_bytes"] == len(content)
        assert measured["arena_bytes"] == run_tflm(content, x).arena_bytes  # what TFLM allocates for it
        assert measured["arena_bytes"] == pytest.approx(predicted_arena_bytes(genome, precision), rel=0.02)
        assert final["fits_device"][precision] == (measured["arena_bytes"] <= 320 * 1024
                                                   and measured["flash_bytes"] <= 1024 * 1024)
    assert set(final["metrics"]["tflite"]["int8"]["test_accuracy"]) == {"background", "grasp", "dont_grasp", "mean"}
    deliverable = final["deliverable"]  # the file at the search's precision, judged on its measured figures
    delivered = final["measured"][deliverable["precision"]]
    assert deliverable["url"] == final["artifacts"][deliverable["artifact"]]
    assert (deliverable["arena_bytes"], deliverable["flash_bytes"], deliverable["fits_device"]) == (
        delivered["arena_bytes"], delivered["flash_bytes"], final["fits_device"][deliverable["precision"]])
    for contradiction in deliverable["contradictions"]:  # the measured and predicted figure on either side
        assert (contradiction["measured_bytes"] <= contradiction["limit_bytes"]) != (
            contradiction["predicted_bytes"] <= contradiction["limit_bytes"])


def assert_metrics_match_the_database(stack: Stack) -> None:
    """The live API's /metrics says what SQL holds (candidates, searches, final trainings by status)."""
    text = httpx.get(f"{stack.base_url}/metrics", timeout=10).text
    families = {f.name: f for f in text_string_to_metric_families(text)}
    for metric, table in (("affnas_candidates", "candidates"), ("affnas_searches", "searches"),
                          ("affnas_final_trainings", "final_models")):
        counted = {status: float(n) for status, n in db_rows(stack, f"SELECT status, count(*) FROM {table} "
                                                                     "GROUP BY status")}
        scraped = {s.labels["status"]: s.value for s in families[metric].samples if s.value}
        assert scraped == counted, (metric, scraped, counted)
    assert families["affnas_queue_jobs"].samples[0].value == 0.0


def assert_logs_are_json_lines_with_ids(stack: Stack, search_id: int, candidates: list[dict[str, Any]]) -> None:
    """Every process logs JSON lines; a worker's lines about a child carry the child's, run's and search's ids."""
    for name in ("api", "w1", "w2"):
        lines = [json.loads(line) for line in stack.log(name).splitlines() if line.strip()]
        assert lines and all({"time", "level", "logger", "message"} <= set(line) for line in lines), name
    worker_lines = [json.loads(line) for name in ("w1", "w2") for line in stack.log(name).splitlines()
                    if line.strip()]
    trained = {c["id"]: c["run"] for c in candidates if c["status"] == "succeeded"}
    about_children = [line for line in worker_lines if line.get("candidate_id") in trained]
    assert {line["candidate_id"] for line in about_children} == set(trained)
    assert all(line["search_id"] == search_id and line["run_id"] == trained[line["candidate_id"]]
               for line in about_children if "search_id" in line)


def test_killed_worker_child_is_retried_and_nothing_is_lost(stack: Stack) -> None:
    stack.start_worker("doomed")
    # long enough per child (no early stop) that the kill lands mid-training
    submitted = stack.submit(flops_multipliers=[1.0], epochs=40, patience=40)
    victim = wait_for_running(stack, submitted["id"], worker="doomed")
    progress = wait_for_progress(stack, submitted["id"], victim["id"])
    assert progress["epoch"] >= 1 and progress["loss"] > 0
    stack.kill("doomed", signal.SIGKILL)
    stack.start_worker("w2")
    stack.start_worker("w3")
    search = stack.wait(submitted["id"])
    assert search["status"] == "succeeded", search
    assert_consistent(stack, search, children=SMALL_SEARCH["children"], generations=SMALL_SEARCH["generations"])
    [(status, attempts, worker)] = db_rows(
        stack, f"SELECT status, attempts, worker FROM candidates WHERE id = {victim['id']}")
    assert status == "succeeded" and attempts == 1 and worker in ("w2", "w3")
    duplicates = db_rows(stack, "SELECT generation_id, slot, count(*) FROM candidates WHERE slot IS NOT NULL "
                                "GROUP BY generation_id, slot HAVING count(*) > 1")
    assert duplicates == []


@pytest.mark.parametrize("strategy", [
    {"strategy": "random"},
    {"strategy": "aging", "mutation": "resample", "population": 3, "sample_size": 2},
])
def test_every_strategy_completes_through_the_queue_despite_a_killed_worker(stack: Stack, strategy: dict) -> None:
    """The barrier, retries and recovery are the planner's, whatever the strategy proposes."""
    stack.start_worker("doomed")
    stack.wait_workers({"doomed"})
    submitted = stack.submit(flops_multipliers=[0.25], epochs=8, patience=8, **strategy)
    assert submitted["strategy"] == strategy["strategy"]
    victim = wait_for_running(stack, submitted["id"], worker="doomed")
    wait_for_progress(stack, submitted["id"], victim["id"])
    stack.kill("doomed", signal.SIGKILL)
    stack.start_worker("w2")
    stack.start_worker("w3")
    search = stack.wait(submitted["id"])
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=SMALL_SEARCH["children"],
                                   generations=SMALL_SEARCH["generations"])
    slotted = [c for c in candidates if c["slot"] is not None]
    if strategy["strategy"] == "random":
        assert {c["mutation"] for c in slotted} == {"random sample"}
    else:  # the first generation fills the population of 3 at random, the second mutates tournament winners
        assert {c["mutation"] for c in slotted if c["generation"] == 1} == {"random sample"}
        assert all(c["mutation"] != "random sample" for c in slotted if c["generation"] == 2)
    [(status, attempts)] = db_rows(stack, f"SELECT status, attempts FROM candidates WHERE id = {victim['id']}")
    assert status == "succeeded" and attempts == 1
    assert search["budget"]["children_trained"] == sum(c["status"] == "succeeded" for c in slotted)
    assert search["budget"]["images_trained"] > 0


def test_halving_with_inheritance_survives_a_worker_killed_mid_rung(stack: Stack) -> None:
    """A later rung's child whose worker dies is retried from its checkpoint of the rung before."""
    stack.start_worker("doomed")
    stack.wait_workers({"doomed"})
    # rungs of 13 and 40 epochs (eta 3, three children: one goes on); the second is long enough to be killed in
    submitted = stack.submit(flops_multipliers=[1.0], epochs=40, patience=40, fidelity="halving", inherit=True)
    assert (submitted["fidelity"], submitted["eta"], submitted["rung_epochs"], submitted["inherit"]) == (
        "halving", 3, [13, 40], True)

    def on_its_second_rung() -> dict[str, Any] | None:
        running = [c for c in stack.candidates(submitted["id"], status="running") if c["rung"] == 1]
        return next((c for c in running if c["progress"] and c["progress"]["epoch"] > 13), None)

    victim = wait_until(on_its_second_rung, "no child reached its second rung", timeout_s=300, interval_s=0.2)
    stack.kill("doomed", signal.SIGKILL)
    stack.start_worker("w2")
    search = stack.wait(submitted["id"])
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=SMALL_SEARCH["children"],
                                   generations=SMALL_SEARCH["generations"])
    [(status, attempts, rung, epochs_run, history)] = db_rows(
        stack, f"SELECT status, attempts, rung, epochs_run, history FROM candidates WHERE id = {victim['id']}")
    assert (status, attempts, rung) == ("succeeded", 1, 1)
    # resumed from its rung-0 checkpoint after 13 epochs: one learning curve, each epoch once
    assert [point["epoch"] for point in history] == list(range(1, epochs_run + 1))
    for generation in (1, 2):
        mine = [c for c in candidates if c["generation"] == generation and c["slot"] is not None]
        assert sorted(c["rung"] for c in mine if c["status"] == "succeeded") in ([0, 0, 1], [0, 1], [1], [])
        assert all(c["fully_trained"] == (c["rung"] == 1 or c["epochs_run"] < c["epochs_target"])
                   for c in mine if c["status"] == "succeeded")
    second = [c for c in candidates if c["generation"] == 2 and c["status"] == "succeeded"]
    best_first = next(r["best"] for r in search["runs"])
    assert second and all(c["inherited"]["parent_candidate_id"] > 0 for c in second)
    assert all(c["inherited"]["params"] > 0 for c in second), [c["inherited"] for c in second]
    assert best_first["fully_trained"]


def test_redis_flushed_mid_search_loses_nothing(stack: Stack) -> None:
    stack.start_worker("w1")
    submitted = stack.submit(generations=3)
    wait_for_running(stack, submitted["id"])
    assert stack.redis().llen("rq:queue:affnas") > 0
    stack.redis().flushdb()
    search = stack.wait(submitted["id"])
    assert search["status"] == "succeeded", search
    assert_consistent(stack, search, children=SMALL_SEARCH["children"], generations=3)


def test_cancel_withdraws_queued_work_and_stops_running_children(stack: Stack) -> None:
    stack.start_worker("w1")
    # children that train far longer than the test waits (no early stop), so the cancel lands mid-training
    submitted = stack.submit(generations=30, epochs=500, patience=500)
    running = wait_for_running(stack, submitted["id"])
    wait_for_progress(stack, submitted["id"], running["id"])
    with stack.client as c:
        response = c.post(f"/searches/{submitted['id']}/cancel")
    assert response.status_code == 200, response.text
    assert response.json()["status"] == "cancelled"
    search = stack.wait(submitted["id"], until=("cancelled",))
    assert search["status"] == "cancelled"
    wait_until(lambda: not stack.candidates(submitted["id"], status="running"),
               "children still running 60 s after the cancel", timeout_s=60, interval_s=0.5)
    candidates = stack.candidates(submitted["id"])
    assert not [c for c in candidates if c["status"] in ("queued", "running")]
    assert {c["error"] for c in candidates if c["status"] == "failed"} <= {
        "cancelled before training", "cancelled during training"}
    assert "cancelled during training" in {c["error"] for c in candidates}
    assert stack.redis().llen("rq:queue:affnas") == 0
    with stack.client as c:
        assert c.post(f"/searches/{submitted['id']}/cancel").status_code == 409


def test_identical_search_reuses_every_result_from_the_cache(stack: Stack) -> None:
    stack.start_worker("w1")
    first = stack.wait(stack.submit(flops_multipliers=[0.5])["id"])
    assert first["status"] == "succeeded"
    second = stack.wait(stack.submit(flops_multipliers=[0.5])["id"])
    assert second["status"] == "succeeded", second
    candidates = assert_consistent(stack, second, children=SMALL_SEARCH["children"],
                                   generations=SMALL_SEARCH["generations"])
    slotted = [c for c in candidates if c["slot"] is not None]
    assert {c["status"] for c in slotted} == {"cached"}
    originals = {c["id"]: c for c in stack.candidates(first["id"])}
    for c in slotted:
        source = originals[c["cached_from"]]
        assert source["hash"] == c["hash"] and source["penalty"] == c["penalty"]


def test_child_that_raises_is_recorded_failed_and_the_generation_goes_on(stack: Stack) -> None:
    stack.start_worker("flaky", argv=[sys.executable, str(FAULTY_WORKER), "--name", "flaky"])
    search = stack.wait(stack.submit(flops_multipliers=[1.0], generations=3)["id"])
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=SMALL_SEARCH["children"], generations=3,
                                   allow_failed=True)
    failed = [c for c in candidates if c["status"] == "failed"]
    assert failed and all("injected failure" in c["error"] for c in failed)
    assert len({c["generation"] for c in failed}) >= 2


def test_a_worker_with_no_shared_filesystem_delivers_its_final_models_through_the_store(stack: Stack,
                                                                                       tmp_path: Path) -> None:
    """The worker's data directory is its own (its copy of the dataset): the API serves the files from SQL."""
    from core.datasets.catalog import register_dataset
    from testkit.stack import SMALL_DATASET, SMALL_DATASET_IMAGES

    elsewhere = tmp_path / "another-host"
    register_dataset(SMALL_DATASET, "synthetic", None, elsewhere / "datasets",
                     options={"n_images": SMALL_DATASET_IMAGES, "seed": 3})
    stack.start("remote", "worker", "--name", "remote", env={**stack.env, "AFFNAS_DATA_DIR": str(elsewhere)})
    stack.wait_workers({"remote"})
    search = stack.wait(stack.submit()["id"])
    assert search["status"] == "succeeded", search
    assert not (stack.data_dir / "artifacts").exists()  # nothing reached the API's disk
    assert sorted(p.name for p in (elsewhere / "artifacts").glob("search-*/run-*/final-*/model.onnx")) == [
        "model.onnx"] * 2
    for run in search["runs"]:
        with stack.client as c:
            onnx = c.get(run["final"]["artifacts"]["onnx"].removeprefix("/api/v1"))
        assert onnx.status_code == 200
        worker_copy = (elsewhere / "artifacts" / f"search-{search['id']}" / f"run-{run['id']}"
                       / f"final-{run['final']['id']}" / "model.onnx")
        assert onnx.content == worker_copy.read_bytes()
