"""Faults on a real stack (PostgreSQL, Redis, the API and worker processes, loopback only).

Each scenario ends with the search completed, or failed with a clear reason where nothing
else is honest, and with :func:`assert_nothing_lost`: no candidate lost, duplicated or
stuck. (A worker killed with SIGKILL mid-training is in ``test_search.py``.)
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import httpx
import pytest

from testkit.services import redis_process
from testkit.stack import SMALL_SEARCH, Stack, open_stack
from testkit.tcpproxy import tcp_proxy
from testkit.waiting import wait_until
from tests.e2e.checks import assert_consistent, assert_nothing_lost, db_rows, wait_for_progress, wait_for_running

pytestmark = pytest.mark.slow

FAULTY_WORKER = Path(__file__).with_name("faulty_worker.py")
GENERATIONS, CHILDREN = SMALL_SEARCH["generations"], SMALL_SEARCH["children"]


def finish(stack: Stack, search_id: int, generations: int = GENERATIONS, children: int = CHILDREN,
           allow_failed: bool = False) -> dict:
    search = stack.wait(search_id, timeout_s=300)
    assert search["status"] == "succeeded", search
    assert_consistent(stack, search, children=children, generations=generations, allow_failed=allow_failed)
    assert_nothing_lost(stack, search_id, generations, children)
    return search


def _ended_children(stack: Stack, search_id: int) -> int:
    """Children of the search that have ended (trained, cached or failed), straight from SQL."""
    [(n,)] = db_rows(stack, f"SELECT count(*) FROM candidates WHERE search_id = {search_id} "
                            "AND status IN ('succeeded', 'cached', 'failed')")
    return int(n)


OUTAGE_CAP_S = 45.0
"""The longest the test keeps PostgreSQL away (a worker waits up to 60 s for it)."""


def test_the_api_restarted_mid_search(stack: Stack) -> None:
    stack.start_worker("w1")
    submitted = stack.submit(generations=3, epochs=3, patience=3)
    wait_for_running(stack, submitted["id"])
    stack.kill("api", signal.SIGKILL)
    before = _ended_children(stack, submitted["id"])
    wait_until(lambda: _ended_children(stack, submitted["id"]) > before,  # the workers go on without the API
               "no child ended while the API was down", timeout_s=120, interval_s=0.2)
    stack.start_api()
    finish(stack, submitted["id"], generations=3)


def test_redis_restarted_with_its_data_gone(tmp_path: Path) -> None:
    with redis_process(tmp_path / "redis") as redis_server, open_stack(tmp_path, redis_url=redis_server.url) as stack:
        stack.start_worker("w1")
        submitted = stack.submit(generations=3, epochs=10, patience=10)
        wait_for_running(stack, submitted["id"])
        redis_server.kill()
        with stack.client as c:  # the API says what is down instead of failing
            wait_until(lambda: c.get("/health").status_code == 503, "the API did not report Redis as down",
                       timeout_s=30, interval_s=0.2)
        redis_server.start()  # same port, nothing in it
        finish(stack, submitted["id"], generations=3)
        assert stack.procs["w1"].poll() is None, stack.log("w1")[-3000:]  # the worker outlived its Redis


def test_postgresql_unreachable_while_a_child_finishes(tmp_path: Path) -> None:
    """The database goes away near a child's last epoch and comes back once a worker has found it gone.

    The outage lasts from then until a worker logs that it waits the database out (its result in hand), a few
    seconds, bounded by the test: the worker waits up to ``AFFNAS_DB_OUTAGE_S``, 60 s here.
    """
    with tcp_proxy(("127.0.0.1", 5432)) as proxy, open_stack(
        tmp_path, n_images=640, database_port=proxy.port,
        env={"AFFNAS_STALE_AFTER_S": "30", "AFFNAS_DB_OUTAGE_S": "60"},
    ) as stack:
        stack.start_worker("w1")
        stack.start_worker("w2")
        epochs = 12
        submitted = stack.submit(generations=2, epochs=epochs, patience=epochs)  # children of a few seconds each
        running = wait_for_running(stack, submitted["id"])
        wait_for_progress(stack, submitted["id"], running["id"], epochs=epochs - 2)
        proxy.cut(OUTAGE_CAP_S)  # the running child finishes during the outage
        with httpx.Client(base_url=f"{stack.base_url}/api/v1", headers={"Authorization": f"Bearer {stack.key}"},
                          timeout=30) as c:
            during = c.get(f"/searches/{submitted['id']}")
        assert during.status_code == 503 and "unreachable" in during.json()["detail"]
        wait_until(lambda: "database unreachable" in stack.log("w1") + stack.log("w2"),
                   "no worker found the database unreachable", timeout_s=OUTAGE_CAP_S, interval_s=0.2)
        proxy.cut(0)  # a worker waits it out rather than losing its result
        finish(stack, submitted["id"], generations=2)
        assert proxy.refused > 0


def test_children_whose_training_diverges_are_failed_and_the_search_goes_on(stack: Stack) -> None:
    env = {**stack.env, "AFFNAS_TEST_FAULT": "nan"}
    stack.start("nan-worker", env=env, argv=[sys.executable, str(FAULTY_WORKER), "--name", "nan-worker"])
    submitted = stack.submit(flops_multipliers=[1.0], generations=3)
    search = finish(stack, submitted["id"], generations=3, allow_failed=True)
    failed = [c for c in stack.candidates(search["id"]) if c["status"] == "failed"]
    assert failed and all("training diverged" in c["error"] for c in failed)


def test_a_full_artifact_disk_fails_the_final_training_with_the_reason(stack: Stack) -> None:
    env = {**stack.env, "AFFNAS_TEST_FAULT": "disk_full"}
    stack.start("full-disk", env=env, argv=[sys.executable, str(FAULTY_WORKER), "--name", "full-disk"])
    submitted = stack.submit(flops_multipliers=[1.0])
    search = stack.wait(submitted["id"], timeout_s=300)
    assert search["status"] == "failed"
    [run] = search["runs"]
    assert run["status"] == "failed" and run["final"]["status"] == "failed"
    assert "No space left on device" in run["final"]["error"]
    assert "final training" in (search["status_reason"] or "") and "No space left" in search["status_reason"]
    assert_consistent(stack, search, children=CHILDREN, generations=GENERATIONS)
    assert_nothing_lost(stack, submitted["id"], GENERATIONS, CHILDREN)
