"""``affnas submit --objective pareto``, ``affnas results`` and ``affnas front`` of a pareto search, against a live
API server (uvicorn in a thread, real HTTP) on PostgreSQL and SQLite."""

from __future__ import annotations

import json
import re
from typing import Any

import httpx
import pytest

from affnas.client_commands import RESULT_FIELDS
from tests.support.cli import run
from tests.support.finished import Finished, finished_search

API = "/api/v1"
PARETO = {"objective": "pareto", "final_front": 2, "population": 4, "constraints": ["latency"]}




@pytest.fixture
def pareto(store, tmp_path) -> Finished:
    return finished_search(store, tmp_path / "artifacts", **PARETO)



def api_get(base: str, key: str, path: str) -> Any:
    response = httpx.get(f"{base}{API}{path}", headers={"Authorization": f"Bearer {key}"}, timeout=10)
    response.raise_for_status()
    return response.json()


def test_submit_takes_the_objective_and_final_front_from_the_servers_document(capsys, base, team_key):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                           "--multipliers", "0.5,2", "--generations", "2", "--children", "3", "--epochs", "1",
                           "--objective", "pareto", "--final-front", "3")
    assert (status, err) == (0, "")
    search = api_get(base, team_key, f"/searches/{int(out)}")
    assert (search["objective"], search["final_front"], search["strategy"]) == ("pareto", 3, "nsga2")
    assert [run["multiplier"] for run in search["runs"]] == [2.0]


@pytest.mark.parametrize(("argv", "named"), [
    (["--final-front", "3"], "final_front: Value error, final_front is a parameter of objective 'pareto', not of "
     "'threshold' (--final-front)"),
    (["--objective", "pareto", "--strategy", "aging"], "strategy: Value error, objective pareto evolves its "
     "population by NSGA-II (strategy nsga2); got 'aging' (--strategy)"),
    (["--objective", "pareto", "--final-front", "21"], "final_front: Input should be less than or equal to 20 "
     "(--final-front)"),
])
def test_submit_refused_for_its_objective_exits_2_naming_the_option(capsys, base, team_key, orchestrator, argv,
                                                                     named):
    status, out, err = run(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                           "--generations", "2", "--children", "3", "--epochs", "1", *argv)
    assert (status, out) == (2, "")
    assert named in err
    assert orchestrator.started == []


def test_results_of_a_pareto_search_are_a_row_per_front_member(capsys, base, pareto):
    front = api_get(base, pareto.team_key, f"/searches/{pareto.search_id}/front")
    search = api_get(base, pareto.team_key, f"/searches/{pareto.search_id}")
    status, out, _ = run(capsys, "results", str(pareto.search_id), "--format", "json", "--url", base,
                         "--key", pareto.team_key)
    assert status == 0
    rows = json.loads(out)
    assert [list(row) for row in rows] == [list(RESULT_FIELDS)] * len(front["members"])
    assert [(r["candidate"], r["rank_position"]) for r in rows] == [
        (m["id"], m["rank_position"]) for m in front["members"]]
    [run_] = search["runs"]
    finals = {f["candidate"]: f for f in run_["finals"]}
    assert len(finals) == 2
    for row in rows:
        assert (row["run"], row["multiplier"]) == (run_["id"], run_["multiplier"])
        final = finals.get(row["candidate"])
        if final is None:
            assert row["final_status"] is None and row["delivered_arena_bytes"] is None
        else:  # its final's delivered figures
            measured = final["measured"][search["precision"]]
            assert (row["final_status"], row["delivered_arena_bytes"], row["delivered_flash_bytes"]) == (
                "succeeded", measured["arena_bytes"], measured["flash_bytes"])
            assert row["test_accuracy"] == final["metrics"]["test_accuracy"]
    status, out, _ = run(capsys, "results", str(pareto.search_id), "--url", base, "--key", pareto.team_key)
    _judged_by, header, *lines = out.splitlines()
    lines, notes = lines[:len(rows)], lines[len(rows):]
    assert header.split()[:2] == ["rank", "final"]
    assert notes == [f"candidate {r['candidate']}: the measured figures contradict the prediction: "
                     f"{r['contradictions']}" for r in rows if r["contradictions"]]
    for line, row in zip(lines, rows, strict=True):
        assert line.split()[:2] == [str(row["rank_position"]), row["final_status"] or "-"]
        assert line.endswith(row["genome"])


def test_front_lists_the_members_and_the_hypervolume_by_generation(capsys, base, pareto):
    front = api_get(base, pareto.team_key, f"/searches/{pareto.search_id}/front")
    status, out, _ = run(capsys, "front", str(pareto.search_id), "--url", base, "--key", pareto.team_key)
    assert status == 0
    header, *lines, volumes = out.splitlines()
    assert header.split() == ["rank", "candidate", "error", "latency", "s", "arena", "KiB", "final", "genome"]
    assert [line.split()[1] for line in lines] == [str(m["id"]) for m in front["members"]]
    assert volumes.startswith("hypervolume (reference: error 1, latency ")
    assert re.findall(r"generation (\d+) ([\d.]+)", volumes) == [
        (str(h["generation"]), f"{h['hypervolume']:.4f}") for h in front["hypervolume"]]
    status, out, _ = run(capsys, "front", str(pareto.search_id), "--format", "json", "--url", base,
                         "--key", pareto.team_key)
    assert (status, json.loads(out)) == (0, front)


def test_front_of_a_threshold_search_exits_2_saying_it_has_none(capsys, base, store, tmp_path):
    threshold = finished_search(store, tmp_path / "artifacts")
    status, out, err = run(capsys, "front", str(threshold.search_id), "--url", base, "--key", threshold.team_key)
    assert (status, out) == (2, "")
    assert f"search {threshold.search_id} has no front: its objective is threshold" in err
