"""End-to-end: real PostgreSQL, Redis, ``affnas serve`` and two ``affnas worker`` processes with
``AFFNAS_TRAINER=simulated`` run a search to its end: every result marked simulated, in SQL and over HTTP, no final
training, the workers without torch."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.simulated import FINAL_SKIPPED
from testkit.stack import SMALL_SEARCH, open_stack
from tests.e2e.checks import assert_consistent, assert_nothing_lost, db_rows

pytestmark = pytest.mark.slow

ALLOWED = {"AFFNAS_TRAINER": "simulated", "AFFNAS_ALLOW_SIMULATED": "true"}


def test_simulated_workers_run_a_search_to_its_end_without_a_final_training(tmp_path: Path) -> None:
    with open_stack(tmp_path, env=ALLOWED) as stack:
        workers = {"sim-1": stack.start_worker("sim-1"), "sim-2": stack.start_worker("sim-2")}
        stack.wait_workers(set(workers))
        submitted = stack.submit()
        search = stack.wait(submitted["id"], timeout_s=180)
        for name, proc in workers.items():  # still running: what each worker process has mapped
            maps = Path(f"/proc/{proc.pid}/maps").read_text()
            assert "libtorch" not in maps, f"{name} loaded torch"
        assert (search["status"], search["simulated"], search["status_reason"]) == ("succeeded", True,
                                                                                   FINAL_SKIPPED), search
        candidates = assert_consistent(stack, search, children=SMALL_SEARCH["children"],
                                       generations=SMALL_SEARCH["generations"])
        trained = [c for c in candidates if c["status"] in ("succeeded", "cached")]
        assert trained and all(c["simulated"] for c in trained)
        assert {c["worker"] for c in candidates if c["status"] == "succeeded"} <= set(workers)
        assert [(run["status"], run["finals"]) for run in search["runs"]] == [("succeeded", [])] * 2
        assert_nothing_lost(stack, search["id"], SMALL_SEARCH["generations"], SMALL_SEARCH["children"])
        sid = search["id"]
        assert db_rows(stack, f"SELECT count(*) FROM final_models f JOIN runs r ON r.id = f.run_id "
                              f"WHERE r.search_id = {sid}") == [(0,)]
        assert db_rows(stack, f"SELECT simulated FROM searches WHERE id = {sid}") == [(True,)]
        assert db_rows(stack, f"SELECT count(*) FROM candidates WHERE search_id = {sid} "
                              "AND status IN ('succeeded', 'cached') AND NOT simulated") == [(0,)]
