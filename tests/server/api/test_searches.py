"""POST/GET /searches, GET /searches/{id}, POST /searches/{id}/cancel, on PostgreSQL and SQLite."""

from __future__ import annotations

import pytest

from core.datasets.catalog import register_dataset
from search_space.devices import PAPER_MULTIPLIERS, STM32F746G_DISCO
from testkit.factories import add_final, add_generation
from tests.server.api.helpers import API, row_counts, search_body


def _submit(client, auth, **changes):
    response = client.post(f"{API}/searches", json=search_body(**changes), headers=auth)
    assert response.status_code == 201, response.text
    return response.json()


def test_submit_answers_201_with_the_queued_search(api_client, auth, orchestrator):
    search = _submit(api_client, auth)
    assert search["status"] == "queued"
    assert search["status_reason"] is None
    assert (search["dataset"], search["device"]) == ("synthetic", "stm32f746g-disco")
    assert (search["generations"], search["children"], search["epochs"], search["seed"]) == (2, 3, 1, 7)
    assert search["base_flops"] == 13_400_000
    expected = {"epochs": 1, "batch_size": 64, "lr": 0.001, "patience": 3, "penalty": "accuracy", "seed": 7,
                "val_fraction": 0.15}
    assert {k: search["recipe"].get(k) for k in expected} == expected
    assert search["search_space"]["input_size"] == {"low": 32, "high": 64, "step": 2}
    runs = search["runs"]
    assert [r["multiplier"] for r in runs] == [0.5, 1.0]
    assert [r["flops_threshold"] for r in runs] == [6_700_000, 13_400_000]
    assert runs[1]["predicted_latency_budget_s"] == pytest.approx(13.4 * 0.054 + 0.2648)
    for run in runs:
        assert run["status"] == "queued" and run["generation"] == 0
        assert run["best"] is None and run["final"] is None
        assert run["candidate_counts"] == dict.fromkeys(
            ["queued", "running", "succeeded", "failed", "rejected", "cached"], 0)
    assert orchestrator.started == [search["id"]]


def test_defaults_are_the_papers_seven_multipliers(api_client, auth):
    body = search_body()
    del body["flops_multipliers"], body["seed"]
    response = api_client.post(f"{API}/searches", json=body, headers=auth)
    assert response.status_code == 201
    search = response.json()
    assert search["flops_multipliers"] == list(PAPER_MULTIPLIERS)
    assert [r["flops_threshold"] for r in search["runs"]] == [
        round(13_400_000 * m) for m in PAPER_MULTIPLIERS]
    assert search["seed"] == 0


def test_every_submitted_parameter_is_kept(api_client, auth, store):
    search = _submit(api_client, auth, base_flops=10_000_000, flops_multipliers=[6, 0.25], batch_size=16, lr=0.01,
                     patience=2, penalty="val_loss", search_space={"input_size": {"low": 40, "high": 48}})
    assert [r["flops_threshold"] for r in search["runs"]] == [60_000_000, 2_500_000]
    assert (search["batch_size"], search["lr"], search["patience"], search["penalty"]) == (16, 0.01, 2, "val_loss")
    assert search["recipe"]["batch_size"] == 16 and search["recipe"]["penalty"] == "val_loss"
    assert search["search_space"]["input_size"] == {"low": 40, "high": 48, "step": 2}
    from core.db.models import Search

    with store.session_factory() as session:
        row = session.get_one(Search, search["id"])
        assert row.request["base_flops"] == 10_000_000 and "device" not in row.request


def test_precision_and_constraints_default_to_int8_under_every_constraint(api_client, auth, store):
    search = _submit(api_client, auth)
    assert (search["precision"], search["constraints"]) == ("int8", ["latency", "sram", "flash"])
    listed = api_client.get(f"{API}/searches", headers=auth).json()["items"][0]
    assert (listed["precision"], listed["constraints"]) == ("int8", ["latency", "sram", "flash"])
    from core.db.models import Search

    with store.session_factory() as session:
        row = session.get_one(Search, search["id"])
        assert (row.precision, row.constraints) == ("int8", ["latency", "sram", "flash"])


def test_precision_and_constraints_are_kept_in_the_order_they_are_checked(api_client, auth, store):
    search = _submit(api_client, auth, precision="fp32", constraints=["flash", "latency"])
    assert (search["precision"], search["constraints"]) == ("fp32", ["latency", "flash"])
    again = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()
    assert (again["precision"], again["constraints"]) == ("fp32", ["latency", "flash"])
    from core.db.models import Search

    with store.session_factory() as session:
        row = session.get_one(Search, search["id"])
        assert (row.precision, row.constraints) == ("fp32", ["latency", "flash"])
        assert row.request["constraints"] == ["latency", "flash"] and row.request["precision"] == "fp32"


@pytest.mark.parametrize(("constraints", "message"), [
    (["sram"], "must include 'latency'"),
    (["latency", "flash", "flash"], "duplicate constraints: 'flash'"),
    (["latency", "ram"], "Input should be 'latency', 'sram' or 'flash'"),
])
def test_bad_constraints_say_what_is_wrong(api_client, auth, constraints, message):
    response = api_client.post(f"{API}/searches", json=search_body(constraints=constraints), headers=auth)
    assert response.status_code == 422, response.text
    [error] = response.json()["detail"]
    assert error["loc"][:2] == ["body", "constraints"] and message in error["msg"], error


def test_a_registered_dataset_is_accepted_and_snapshotted(api_client, auth, settings, tmp_path, store):
    files = tmp_path / "umd"
    files.mkdir()
    register_dataset("umd-small", "umd", files, settings.datasets_dir, {"split": "novel"})
    search = _submit(api_client, auth, dataset="umd-small")
    assert search["dataset"] == "umd-small"
    from core.db.models import Dataset, DeviceProfileRow

    with store.session_factory() as session:
        dataset = session.query(Dataset).filter_by(name="umd-small").one()
        assert (dataset.kind, dataset.path, dataset.options) == ("umd", str(files.resolve()), {"split": "novel"})
        device = session.query(DeviceProfileRow).one()
        assert (device.name, device.seconds_per_mflop, device.sram_bytes) == (
            STM32F746G_DISCO.name, 0.054, 320 * 1024)


BAD_BODIES: list[tuple[dict, tuple]] = [
    ({"flops_multipliers": [0.2]}, ("body", "flops_multipliers")),
    ({"flops_multipliers": [6.5]}, ("body", "flops_multipliers")),
    ({"flops_multipliers": [1, 1.0]}, ("body", "flops_multipliers")),
    ({"flops_multipliers": []}, ("body", "flops_multipliers")),
    ({"flops_multipliers": "1"}, ("body", "flops_multipliers")),
    ({"generations": 0}, ("body", "generations")),
    ({"generations": 10_001}, ("body", "generations")),
    ({"generations": 2.5}, ("body", "generations")),
    ({"children": -1}, ("body", "children")),
    ({"children": True}, ("body", "children")),
    ({"epochs": 0}, ("body", "epochs")),
    ({"epochs": "3"}, ("body", "epochs")),
    ({"seed": -1}, ("body", "seed")),
    ({"seed": "x"}, ("body", "seed")),
    ({"base_flops": 0}, ("body", "base_flops")),
    ({"device": "esp32"}, ("body", "device")),
    ({"dataset": "nope"}, ("body", "dataset")),
    ({"dataset": ""}, ("body", "dataset")),
    ({"search_space": {"input_size": {"low": 50, "high": 40}}}, ("body", "search_space")),
    ({"search_space": {"depth": 3}}, ("body", "search_space")),
    ({"search_space": {"activations": ["gelu"]}}, ("body", "search_space")),
    ({"batch_size": 0}, ("body", "batch_size")),
    ({"batch_size": 1}, ("body", "batch_size")),
    ({"final_epochs": 0}, ("body", "final_epochs")),
    ({"lr": 0}, ("body", "lr")),
    ({"patience": 0}, ("body", "patience")),
    ({"penalty": "miou"}, ("body", "penalty")),
    ({"unknown_field": 1}, ("body", "unknown_field")),
    ({"precision": "fp16"}, ("body", "precision")),
    ({"precision": 8}, ("body", "precision")),
    ({"constraints": []}, ("body", "constraints")),
    ({"constraints": "latency"}, ("body", "constraints")),
    ({"constraints": ["latency", "ram"]}, ("body", "constraints")),
    ({"constraints": ["latency", "sram", "sram"]}, ("body", "constraints")),
    ({"constraints": ["sram", "flash"]}, ("body", "constraints")),
]


@pytest.mark.parametrize(("changes", "loc"), BAD_BODIES, ids=[str(c) for c, _ in BAD_BODIES])
def test_a_bad_request_is_422_naming_the_field_and_writes_nothing(api_client, auth, store, orchestrator, changes, loc):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/searches", json=search_body(**changes), headers=auth)
    assert response.status_code == 422, response.text
    errors = response.json()["detail"]
    assert isinstance(errors, list) and errors
    assert any(tuple(e["loc"][:2]) == loc for e in errors), errors
    assert all(isinstance(e["msg"], str) and e["msg"] for e in errors)
    assert row_counts(store.session_factory) == before
    assert orchestrator.started == []


@pytest.mark.parametrize("missing", ["dataset", "generations", "children", "epochs"])
def test_a_missing_required_field_is_422(api_client, auth, missing):
    body = search_body()
    del body[missing]
    response = api_client.post(f"{API}/searches", json=body, headers=auth)
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"] == ["body", missing]


def test_a_body_that_is_not_json_is_422(api_client, auth):
    headers = {**auth, "content-type": "application/json"}
    response = api_client.post(f"{API}/searches", content=b"{not json", headers=headers)
    assert response.status_code == 422


def test_list_is_newest_first_paginated_and_per_team(api_client, auth, store):
    ids = [_submit(api_client, auth, seed=i)["id"] for i in range(3)]
    _, other_key = store.create_team("other-team")
    _submit(api_client, {"Authorization": f"Bearer {other_key}"})
    page = api_client.get(f"{API}/searches", params={"limit": 2}, headers=auth).json()
    assert (page["total"], page["limit"], page["offset"]) == (3, 2, 0)
    assert [s["id"] for s in page["items"]] == ids[::-1][:2]
    assert "runs" not in page["items"][0]
    rest = api_client.get(f"{API}/searches", params={"limit": 2, "offset": 2}, headers=auth).json()
    assert [s["id"] for s in rest["items"]] == [ids[0]]
    assert api_client.get(f"{API}/searches", params={"limit": 0}, headers=auth).status_code == 422


def test_another_teams_search_is_404(api_client, auth, store):
    search_id = _submit(api_client, auth)["id"]
    _, other_key = store.create_team("intruders")
    other = {"Authorization": f"Bearer {other_key}"}
    for method, path in [("GET", ""), ("POST", "/cancel"), ("GET", "/candidates"), ("GET", "/runs/1/model.onnx")]:
        response = api_client.request(method, f"{API}/searches/{search_id}{path}", headers=other)
        assert response.status_code == 404, path
        assert isinstance(response.json()["detail"], str)
    assert api_client.get(f"{API}/searches", headers=other).json()["total"] == 0
    assert api_client.get(f"{API}/searches/{search_id}", headers=auth).status_code == 200


def test_an_unknown_search_is_404(api_client, auth):
    response = api_client.get(f"{API}/searches/999", headers=auth)
    assert response.status_code == 404
    assert response.json() == {"detail": "search 999 not found"}


def test_get_reports_best_counts_and_final(api_client, auth, store):
    search = _submit(api_client, auth)
    run_id = search["runs"][0]["id"]
    ids = add_generation(store.session_factory, run_id, 1, 14)
    view = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()
    run = view["runs"][0]
    assert sum(run["candidate_counts"].values()) == 14
    assert run["candidate_counts"]["succeeded"] == 4 and run["candidate_counts"]["rejected"] == 2
    best = run["best"]
    assert best["status"] in ("succeeded", "cached") and best["id"] in ids
    page = api_client.get(f"{API}/searches/{search['id']}/candidates",
                          params={"run": run_id, "status": ["succeeded", "cached"], "sort": "penalty"},
                          headers=auth).json()
    assert best["id"] == page["items"][0]["id"]
    assert view["runs"][1]["best"] is None

    add_final(store.session_factory, run_id, "running")
    final = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["runs"][0]["final"]
    assert final["status"] == "running" and final["metrics"] is None and final["artifacts"] is None


def test_best_prefers_the_orchestrators_choice(api_client, auth, store):
    from sqlalchemy import update

    from core.db.models import Run

    search = _submit(api_client, auth)
    run_id = search["runs"][0]["id"]
    ids = add_generation(store.session_factory, run_id, 1, 7)
    with store.session_factory.begin() as session:
        session.execute(update(Run).where(Run.id == run_id).values(best_candidate_id=ids[1], generation=1))
    run = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["runs"][0]
    assert run["best"]["id"] == ids[1] and run["generation"] == 1


def test_cancel_calls_the_orchestrator_then_409_once_finished(api_client, auth, orchestrator):
    search_id = _submit(api_client, auth)["id"]
    response = api_client.post(f"{API}/searches/{search_id}/cancel", headers=auth)
    assert response.status_code == 200
    assert response.json()["status"] == "cancelled"
    assert all(r["status"] == "cancelled" for r in response.json()["runs"])
    assert orchestrator.cancelled == [search_id]
    again = api_client.post(f"{API}/searches/{search_id}/cancel", headers=auth)
    assert again.status_code == 409
    assert again.json() == {"detail": f"search {search_id} has already finished (cancelled)"}
    assert orchestrator.cancelled == [search_id]
