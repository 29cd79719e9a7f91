"""End-to-end: a pareto search on real PostgreSQL, Redis, API and worker processes, one worker killed mid-training.

It evolves one population by NSGA-II under successive halving with weight inheritance,
and ends with its front, hypervolume by generation and every final model served, and
with the fault suite's SQL checks (:func:`tests.e2e.checks.assert_nothing_lost`).
"""

from __future__ import annotations

import signal

import pytest

from search_space.devices import STM32F746G_DISCO, flops_threshold
from testkit.stack import Stack
from tests.e2e.checks import (
    assert_consistent,
    assert_nothing_lost,
    db_rows,
    front_of,
    wait_for_progress,
    wait_for_running,
)

pytestmark = pytest.mark.slow

GENERATIONS, CHILDREN = 3, 3
PARETO = {"objective": "pareto", "flops_multipliers": [0.25, 1.0], "generations": GENERATIONS,
          "children": CHILDREN, "population": 2, "final_front": 2, "fidelity": "halving", "inherit": True,
          "epochs": 12, "patience": 12, "constraints": ["latency"]}
"""Rungs of 4 and 12 epochs (eta 3: one child of three goes on); a population of two, full after two generations,
so the third's children are mutations of trained members and start from their weights."""


def test_a_pareto_search_survives_a_killed_worker_and_serves_its_front_and_finals(stack: Stack) -> None:
    stack.start_worker("doomed")
    stack.wait_workers({"doomed"})
    submitted = stack.submit(**PARETO)
    assert (submitted["objective"], submitted["strategy"], submitted["final_front"], submitted["rung_epochs"]) == (
        "pareto", "nsga2", 2, [4, 12])
    victim = wait_for_running(stack, submitted["id"], worker="doomed")
    wait_for_progress(stack, submitted["id"], victim["id"])
    stack.kill("doomed", signal.SIGKILL)
    stack.start_worker("w2")
    stack.start_worker("w3")
    search = stack.wait(submitted["id"], timeout_s=420)
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=CHILDREN, generations=GENERATIONS)
    assert_nothing_lost(stack, search["id"], GENERATIONS, CHILDREN)
    [(status, attempts)] = db_rows(stack, f"SELECT status, attempts FROM candidates WHERE id = {victim['id']}")
    assert status == "succeeded" and attempts == 1  # retried once its worker stopped beating

    [run] = search["runs"]
    assert (run["multiplier"], run["flops_threshold"]) == (1.0, flops_threshold(1.0))
    trained = [c for c in candidates if c["status"] in ("succeeded", "cached") and c["fully_trained"]]
    third = [c for c in candidates if c["generation"] == 3 and c["slot"] is not None]
    assert third and all(c["inherited"] and c["inherited"]["parent_candidate_id"] > 0 for c in third
                         if c["status"] == "succeeded" and c["rung"] == 0), third

    with stack.client as c:
        front = c.get(f"/searches/{search['id']}/front").json()
    assert {m["id"] for m in front["members"]} == {c["id"] for c in front_of(trained)}
    assert front["reference_point"] == {
        "validation_error": 1.0, "predicted_latency_s": pytest.approx(
            STM32F746G_DISCO.predicted_latency_s(flops_threshold(1.0))),
        "predicted_arena_bytes": STM32F746G_DISCO.sram_bytes}
    volumes = [v["hypervolume"] for v in front["hypervolume"]]
    assert [v["generation"] for v in front["hypervolume"]] == [1, 2, 3]
    assert volumes == sorted(volumes) and 0 < volumes[-1] <= 1

    finals = run["finals"]
    assert len(finals) == min(2, len(front["members"])) and run["final"] == finals[0]
    members = {m["id"]: m for m in front["members"]}
    for final in finals:
        assert final["status"] == "succeeded" and final["candidate"] in members
        assert members[final["candidate"]]["final"]["id"] == final["id"]
        with stack.client as c:
            onnx = c.get(final["artifacts"]["onnx"].removeprefix("/api/v1"))
            metrics = c.get(final["artifacts"]["metrics"].removeprefix("/api/v1"))
        assert onnx.status_code == 200 and len(onnx.content) > 100
        assert metrics.status_code == 200 and "test_accuracy" in metrics.json()
    rows = db_rows(stack, "SELECT f.id, f.candidate_id, f.status, f.attempts, f.job_id FROM final_models f "
                          f"JOIN runs r ON r.id = f.run_id WHERE r.search_id = {search['id']} ORDER BY f.id")
    assert [(fid, cid, st) for fid, cid, st, _, _ in rows] == [
        (f["id"], f["candidate"], "succeeded") for f in finals]
    assert all(job_id == f"affnas-final-{fid}-a{n}" for fid, _, _, n, job_id in rows)
    assert search["progress"]["finals_done"] == search["progress"]["finals_planned"] == len(finals)
