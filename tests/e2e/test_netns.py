"""Workers on hosts of their own: network namespaces, a dataset they never had, a link cut mid-training.

Two workers each run in a network namespace of the test's own (:mod:`testkit.netns`: a veth
pair and a /30 each) and a mount namespace in which the API host's data directory and the
dataset's source are covered by an empty tmpfs, with an empty data directory of their own.
They reach PostgreSQL, Redis and the API only through the host's end of their link. The
team uploads a dataset over the API (it exists only on the API host's disk), and the
workers fetch it with a worker token (``AFFNAS_WORKER_TOKEN``, ``AFFNAS_API_URL``). While
one of them trains a child its link goes down (``ip link set … down``), long enough for the
reconciler to retry the child elsewhere, then comes back: the search ends with nothing lost,
duplicated or stuck (the fault suite's SQL checks).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy.engine import make_url

from testkit import netns
from testkit.stack import Stack, open_stack
from testkit.waiting import wait_until
from tests.e2e.checks import assert_consistent, assert_nothing_lost, db_rows, wait_for_progress, wait_for_running
from tests.support.archives import tree_archive
from tests.worker.fixtures import write_folder

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(netns.available() is not None, reason=netns.available() or "")]

DATASET = "netns-upload"
WORKERS = ("w0", "w1")
# Children long enough (about 20 s) for the test to see one train, cut its link and watch it move.
SEARCH: dict[str, Any] = {"dataset": DATASET, "flops_multipliers": [0.25], "generations": 2, "children": 3,
                          "epochs": 80, "patience": 80, "final_epochs": 1}


def _upload(stack: Stack, source: Path, tmp_path: Path) -> None:
    archive = tree_archive(write_folder(source, n=300), tmp_path / "upload.zip")
    with stack.client as c:
        response = c.post("/datasets", data={"name": DATASET, "kind": "folder"},
                          files={"archive": ("upload.zip", archive.read_bytes(), "application/zip")})
    assert response.status_code == 201, response.text


def _worker_env(stack: Stack, ns: netns.Namespace, token: str, data_dir: Path) -> dict[str, str]:
    """What a worker on another host is given: its own data directory, the stores and the API at the host's end of
    its link, and the worker token."""
    database, redis = make_url(stack.env["AFFNAS_DATABASE_URL"]), make_url(stack.redis_url)
    assert database.port is not None and redis.port is not None
    database = database.set(host=ns.host_address, port=ns.relay(database.port))
    redis = redis.set(host=ns.host_address, port=ns.relay(redis.port))
    api = f"http://{ns.host_address}:{ns.relay(stack.port)}"
    return {**stack.env, "AFFNAS_DATA_DIR": str(data_dir),
            "AFFNAS_DATABASE_URL": database.render_as_string(hide_password=False),
            "AFFNAS_REDIS_URL": redis.render_as_string(hide_password=False),
            "AFFNAS_API_URL": api, "AFFNAS_WORKER_TOKEN": token}


def _candidate(stack: Stack, search_id: int, candidate_id: int) -> dict[str, Any]:
    return next(c for c in stack.candidates(search_id) if c["id"] == candidate_id)


def test_workers_in_namespaces_of_their_own_fetch_an_uploaded_dataset_and_outlive_a_cut_link(tmp_path: Path) -> None:
    with open_stack(tmp_path / "api") as stack, netns.namespaces(len(WORKERS)) as spaces:
        source = tmp_path / "source"
        _upload(stack, source, tmp_path)
        token = stack.affnas("worker-token", "create", "--name", "netns").stdout.strip().splitlines()[-1]
        hidden = [stack.data_dir, source]
        data_dirs = {name: tmp_path / f"{name}-data" for name in WORKERS}
        for (name, ns) in zip(WORKERS, spaces, strict=True):
            data_dirs[name].mkdir()
            stack.start(name, env=_worker_env(stack, ns, token, data_dirs[name]),
                        argv=ns.argv([sys.executable, "-m", "affnas", "worker", "--name", name], hidden))
        stack.wait_workers(set(WORKERS))
        with pytest.raises(httpx.ConnectError):  # the namespace's end is not reachable from outside its link
            httpx.get(f"http://{spaces[0].address}:{stack.port}/api/v1/health", timeout=2)

        submitted = stack.submit(**SEARCH)
        victim = wait_for_running(stack, submitted["id"], timeout_s=180)
        wait_for_progress(stack, submitted["id"], victim["id"])
        cut = spaces[WORKERS.index(victim["worker"])]
        cut.cut()
        other = next(name for name in WORKERS if name != victim["worker"])
        # the reconciler finds the heartbeat stale and the child trains on the worker whose link is up
        wait_until(lambda: _candidate(stack, submitted["id"], victim["id"])["worker"] == other
                   or _candidate(stack, submitted["id"], victim["id"])["status"] == "succeeded",
                   f"candidate {victim['id']} was not retried on {other}", timeout_s=120, interval_s=0.5)
        cut.restore()

        search = stack.wait(submitted["id"], timeout_s=420)
        assert search["status"] == "succeeded", search
        assert_consistent(stack, search, children=SEARCH["children"], generations=SEARCH["generations"])
        assert_nothing_lost(stack, submitted["id"], SEARCH["generations"], SEARCH["children"])
        [(status, worker)] = db_rows(stack, f"SELECT status, worker FROM candidates WHERE id = {victim['id']}")
        assert (status, worker) == ("succeeded", other)
        snapshot = search["dataset_snapshot"]
        assert snapshot is not None
        trained_on = {w for (w,) in db_rows(stack, f"SELECT DISTINCT worker FROM candidates WHERE search_id = "
                                                   f"{submitted['id']} AND status = 'succeeded'")}
        for name in trained_on:  # each worker that trained had to fetch the dataset: it had no other way to it
            fetched = data_dirs[name] / "fetched" / snapshot
            assert fetched.is_dir() and any(fetched.rglob("*.png")), (name, list(data_dirs[name].rglob("*"))[:20])
        for name in WORKERS:
            assert stack.procs[name].poll() is None, stack.log(name)[-3000:]  # both outlived the cut
