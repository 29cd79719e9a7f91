"""End-to-end: the cost options together, through the real queue on both stores, one worker killed mid-training.

A first search gives the team trained candidates on the dataset; a second, with
``predictor``, ``warm_start``, ``start: sampled`` and ``prune``, starts from the first's best,
ranks a pool of proposals by a predictor fitted on the first's results, scores every child it
trains with zero-cost proxies, and survives a worker killed while it trains: the fault suite's
SQL checks (:func:`tests.e2e.checks.assert_nothing_lost`) hold on PostgreSQL and on SQLite.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from core.predictor import MIN_TRAINING_POINTS
from core.recipe import Recipe
from testkit.stack import DATABASES, Stack, open_stack
from tests.e2e.checks import assert_consistent, assert_nothing_lost, db_rows, wait_for_running

pytestmark = pytest.mark.slow

RECIPE: dict[str, Any] = {"epochs": 3, "patience": 3, "final_epochs": 1}
"""The recipe both searches share (the predictor learns only from candidates of the same recipe)."""
FIRST = {"flops_multipliers": [1.0], "generations": 3, "children": 4, "seed": 1, **RECIPE}
SECOND_GENERATIONS, SECOND_CHILDREN = 2, 3
SECOND = {"flops_multipliers": [1.0], "generations": SECOND_GENERATIONS, "children": SECOND_CHILDREN, "seed": 2,
          "predictor": True, "warm_start": True, "start": "sampled", "prune": True, **RECIPE}


@pytest.fixture(params=DATABASES)
def any_stack(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Stack]:
    with open_stack(tmp_path, database=request.param) as s:
        yield s


def test_predictor_warm_start_sampled_start_and_pruning_survive_a_killed_worker(any_stack: Stack) -> None:
    stack = any_stack
    stack.start_worker("w1")
    stack.start_worker("doomed")
    stack.wait_workers({"w1", "doomed"})
    first = stack.wait(stack.submit(**FIRST)["id"], timeout_s=300)
    assert first["status"] == "succeeded", first
    first_trained = {c["id"] for c in stack.candidates(first["id"])
                     if c["status"] in ("succeeded", "cached") and c["fully_trained"]}
    assert len(first_trained) >= MIN_TRAINING_POINTS

    submitted = stack.submit(**SECOND)
    assert (submitted["predictor"], submitted["warm_start"], submitted["start"], submitted["prune"]) == (
        True, True, "sampled", True)
    victim = wait_for_running(stack, submitted["id"], worker="doomed")
    stack.kill("doomed", signal.SIGKILL)  # as soon as it runs: a child of these few crops trains in seconds
    stack.start_worker("w2")
    search = stack.wait(submitted["id"], timeout_s=300)
    assert search["status"] == "succeeded", search
    candidates = assert_consistent(stack, search, children=SECOND_CHILDREN, generations=SECOND_GENERATIONS)
    assert_nothing_lost(stack, search["id"], SECOND_GENERATIONS, SECOND_CHILDREN)
    [(status, attempts)] = db_rows(stack, f"SELECT status, attempts FROM candidates WHERE id = {victim['id']}")
    assert status in ("succeeded", "cached") and attempts == 1  # retried once its worker stopped beating

    [run] = search["runs"]
    # warm start: the first parent is the team's best of the first search that fits this run
    assert run["started_from"] and set(run["started_from"]) <= first_trained
    best_first = min((c for c in stack.candidates(first["id"]) if c["id"] in first_trained),
                     key=lambda c: c["penalty"])
    assert run["started_from"][0] == best_first["id"]
    slotted = [c for c in candidates if c["slot"] is not None]
    parents = db_rows(stack, "SELECT DISTINCT parent_candidate_id FROM candidates WHERE generation = 1 AND "
                             f"slot IS NOT NULL AND search_id = {search['id']}")
    assert parents == [(best_first["id"],)]

    # predictor: fitted on the first search's results, it ranked every generation's pool
    assert [r["generation"] for r in run["predictor"]] == list(range(1, SECOND_GENERATIONS + 1))
    for record in run["predictor"]:
        assert record["fallback"] is None and record["fitted_on"] >= MIN_TRAINING_POINTS, record
        assert record["proposed"] > record["trained"] == SECOND_CHILDREN, record
    assert all(c["predicted_accuracy"] is not None for c in slotted), slotted

    # proxies: every child a worker trained was scored on one batch before it trained
    trained_here = [c for c in slotted if c["status"] == "succeeded"]
    assert trained_here and all(set(c["proxies"] or {}) == {"synflow", "naswot"} for c in trained_here)

    # pruning: whichever children stopped early are recorded so, and none of them leads the run
    epochs = Recipe.model_validate(search["recipe"]).epochs
    for c in slotted:
        if c["pruned"]:
            assert not c["fully_trained"] and c["epochs_run"] < epochs and c["prune_reason"], c
    assert not run["best"]["pruned"] and run["best"]["fully_trained"]
