"""Simulated results over HTTP: ``simulated`` on every candidate and on the search (the list, the search, a
candidate's page, the front), and a simulated search that ended without final trainings, saying why."""

from __future__ import annotations

from core.simulated import FINAL_SKIPPED
from tests.core.test_planner_simulated import simulated
from tests.server.api.helpers import API, search_body
from tests.support.planning import drive, hashed_result


def test_the_api_marks_a_simulated_search_and_its_candidates(api_client, auth, store):
    fake = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()
    real = api_client.post(f"{API}/searches", json=search_body(seed=8), headers=auth).json()
    assert (fake["simulated"], real["simulated"]) == (False, False)  # nothing recorded yet
    drive(store.session_factory, fake["id"], simulated)
    drive(store.session_factory, real["id"], hashed_result)

    listed = {s["id"]: s for s in api_client.get(f"{API}/searches", headers=auth).json()["items"]}
    assert (listed[fake["id"]]["simulated"], listed[real["id"]]["simulated"]) == (True, False)
    search = api_client.get(f"{API}/searches/{fake['id']}", headers=auth).json()
    assert (search["status"], search["simulated"], search["status_reason"]) == ("succeeded", True, FINAL_SKIPPED)
    assert [(run["status"], run["final"], run["finals"]) for run in search["runs"]] == [("succeeded", None, [])] * 2
    assert all(run["best"]["simulated"] for run in search["runs"])
    assert (search["progress"]["finals_done"], search["progress"]["finals_planned"]) == (0, 0)

    page = api_client.get(f"{API}/searches/{fake['id']}/candidates", params={"limit": 500}, headers=auth).json()
    trained = [c for c in page["items"] if c["status"] in ("succeeded", "cached")]
    assert trained and all(c["simulated"] for c in trained)
    one = api_client.get(f"{API}/searches/{fake['id']}/candidates/{trained[0]['id']}", headers=auth).json()
    assert one["simulated"] is True

    other = api_client.get(f"{API}/searches/{real['id']}", headers=auth).json()
    assert (other["simulated"], other["status_reason"]) == (False, None)
    assert all(run["final"]["status"] == "succeeded" and not run["best"]["simulated"] for run in other["runs"])
    page = api_client.get(f"{API}/searches/{real['id']}/candidates", params={"limit": 500}, headers=auth).json()
    assert not any(c["simulated"] for c in page["items"])


def test_a_pareto_fronts_members_say_they_are_simulated(api_client, auth, store):
    search = api_client.post(f"{API}/searches", headers=auth, json=search_body(
        objective="pareto", flops_multipliers=[1.0], final_front=2)).json()
    drive(store.session_factory, search["id"], simulated)
    front = api_client.get(f"{API}/searches/{search['id']}/front", headers=auth).json()
    assert front["members"] and all(m["simulated"] and m["final"] is None for m in front["members"])
    assert api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["runs"][0]["finals"] == []
