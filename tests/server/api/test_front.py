"""GET /searches/{id}/front: a pareto search's non-dominated trained candidates, their finals and hypervolume, on
PostgreSQL and SQLite."""

from __future__ import annotations

import pytest

from search_space.devices import STM32F746G_DISCO, flops_threshold
from search_space.pareto import dominates
from tests.server.api.helpers import API, search_body
from tests.support.planning import drive, hashed_result

PARETO = {"objective": "pareto", "flops_multipliers": [0.5, 2.0], "generations": 3, "children": 4,
          "population": 4, "final_front": 3, "constraints": ["latency"]}


def _submit(client, auth, **changes):
    response = client.post(f"{API}/searches", json=search_body(**changes), headers=auth)
    assert response.status_code == 201, response.text
    return response.json()


def _point(candidate):
    return (candidate["penalty"], candidate["predicted_latency_s"], candidate["predicted_arena_bytes"])


def _trained(client, auth, search_id):
    page = client.get(f"{API}/searches/{search_id}/candidates", params={"status": ["succeeded", "cached"],
                                                                         "limit": 500}, headers=auth).json()
    return [c for c in page["items"] if c["fully_trained"] and c["penalty"] is not None]


@pytest.fixture
def pareto_search(api_client, auth, store):
    search = _submit(api_client, auth, **PARETO)
    drive(store.session_factory, search["id"], hashed_result)
    return search["id"]


def test_the_front_is_exactly_the_non_dominated_trained_candidates(api_client, auth, pareto_search):
    response = api_client.get(f"{API}/searches/{pareto_search}/front", headers=auth)
    assert response.status_code == 200, response.text
    front = response.json()
    assert front["search_id"] == pareto_search
    assert front["objectives"] == ["validation_error", "predicted_latency_s", "predicted_arena_bytes"]
    trained = _trained(api_client, auth, pareto_search)
    assert len(trained) >= 8
    expected = {c["id"] for c in trained if not any(dominates(_point(o), _point(c)) for o in trained)}
    members = front["members"]
    assert {m["id"] for m in members} == expected
    latencies = [m["predicted_latency_s"] for m in members]
    assert latencies == sorted(latencies)  # fastest first
    by_id = {c["id"]: c for c in trained}
    for member in members:  # each as the candidates list gives it, with its rank and final
        assert {k: v for k, v in member.items() if k not in ("rank_position", "final")} == by_id[member["id"]]
    positions = sorted(m["rank_position"] for m in members)
    assert positions == list(range(len(members)))  # the front is rank 0: it comes first in the selection order


def test_the_reference_point_is_the_worst_error_the_runs_threshold_and_the_sram(api_client, auth, pareto_search):
    front = api_client.get(f"{API}/searches/{pareto_search}/front", headers=auth).json()
    device = STM32F746G_DISCO
    assert front["reference_point"] == {
        "validation_error": 1.0, "predicted_latency_s": pytest.approx(device.predicted_latency_s(flops_threshold(2.0))),
        "predicted_arena_bytes": device.sram_bytes}
    assert front["ideal_point"] == {"validation_error": 0.0,
                                    "predicted_latency_s": pytest.approx(device.predicted_latency_s(0)),
                                    "predicted_arena_bytes": 0}


def test_the_hypervolume_is_given_per_generation_and_never_decreases(api_client, auth, pareto_search):
    volumes = api_client.get(f"{API}/searches/{pareto_search}/front", headers=auth).json()["hypervolume"]
    assert [v["generation"] for v in volumes] == [1, 2, 3]
    values = [v["hypervolume"] for v in volumes]
    assert all(0 < v <= 1 for v in values)
    assert values == sorted(values)


def test_the_final_models_are_front_members_spread_along_latency(api_client, auth, pareto_search):
    front = api_client.get(f"{API}/searches/{pareto_search}/front", headers=auth).json()
    finals = [m for m in front["members"] if m["final"] is not None]
    assert len(finals) == min(3, len(front["members"]))
    members = front["members"]
    if len(members) > 3:  # the fastest and the slowest are among them
        assert {members[0]["id"], members[-1]["id"]} <= {m["id"] for m in finals}
    search = api_client.get(f"{API}/searches/{pareto_search}", headers=auth).json()
    assert (search["objective"], search["final_front"], search["strategy"]) == ("pareto", 3, "nsga2")
    [run] = search["runs"]
    assert run["multiplier"] == 2.0
    assert {f["candidate"] for f in run["finals"]} == {m["id"] for m in finals}
    assert run["final"] == run["finals"][0]
    assert run["final"]["candidate"] == min(finals, key=lambda m: m["rank_position"])["id"]
    assert search["progress"]["finals_planned"] == search["progress"]["finals_done"] == len(finals)
    for member in finals:
        final = member["final"]
        assert final["status"] == "succeeded" and final["candidate"] == member["id"]
        onnx = api_client.get(final["artifacts"]["onnx"], headers=auth)
        assert onnx.status_code == 200 and onnx.content.startswith(b"stand-in onnx")
        assert final["artifacts"]["onnx"] == f"{API}/searches/{pareto_search}/finals/{final['id']}/model.onnx"
    by_run = api_client.get(f"{API}/searches/{pareto_search}/runs/{run['id']}/model.onnx", headers=auth)
    assert by_run.status_code == 200  # the run's own link serves its best-ranked final model


def test_a_pareto_search_is_one_run_under_the_largest_multiplier_evolved_by_nsga2(api_client, auth, orchestrator):
    search = _submit(api_client, auth, objective="pareto", flops_multipliers=[1.0, 4.0, 0.5])
    assert (search["objective"], search["final_front"], search["strategy"]) == ("pareto", 5, "nsga2")
    assert search["population"] == 12  # nsga2's population, 4 × children
    [run] = search["runs"]
    assert (run["multiplier"], run["flops_threshold"], run["finals"], run["final"]) == (4.0, flops_threshold(4.0),
                                                                                          [], None)
    assert search["progress"]["children_planned"] == 2 * 3 and search["progress"]["finals_planned"] == 5
    threshold = _submit(api_client, auth)
    assert (threshold["objective"], threshold["final_front"], threshold["strategy"]) == ("threshold", None,
                                                                                           "evolution")
    assert len(threshold["runs"]) == 2 and threshold["progress"]["finals_planned"] == 2


def test_a_threshold_search_has_no_front_and_an_unknown_one_is_404(api_client, auth, orchestrator):
    search = _submit(api_client, auth)
    response = api_client.get(f"{API}/searches/{search['id']}/front", headers=auth)
    assert response.status_code == 409
    assert "has no front" in response.json()["detail"] and "threshold" in response.json()["detail"]
    assert api_client.get(f"{API}/searches/999/front", headers=auth).status_code == 404


def test_another_teams_front_is_404(api_client, auth, store, pareto_search):
    _, other_key = store.create_team("other-front-team")
    response = api_client.get(f"{API}/searches/{pareto_search}/front",
                              headers={"Authorization": f"Bearer {other_key}"})
    assert response.status_code == 404
