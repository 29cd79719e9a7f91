"""Hostile and careless input: every answer is a documented 4xx in JSON, never a 5xx, and nothing is written.

Each case is one that a fuzzing run or a careless client found answered with a 500, accepted
and failing later, or accepted unbounded. Run on PostgreSQL and SQLite.
"""

from __future__ import annotations

import json

import pytest

from tests.server.api.helpers import API, row_counts, search_body

INT32_MAX = 2**31 - 1


def _post_raw(client, auth, body: bytes | str):
    return client.post(f"{API}/searches", content=body, headers={**auth, "content-type": "application/json"})


def _assert_422_naming(response, loc_prefix: tuple[str, ...]) -> list[dict]:
    assert response.status_code == 422, response.text[:300]
    errors = response.json()["detail"]
    assert any(tuple(e["loc"][: len(loc_prefix)]) == loc_prefix for e in errors), errors
    assert all(isinstance(e["msg"], str) and e["msg"] for e in errors)
    return errors


# -- integers that do not fit their column ------------------------------------------------------
@pytest.mark.parametrize("path", [
    f"/searches/{2**31}", f"/searches/{2**63}", f"/searches/{2**31}/candidates", f"/searches/{2**31}/cancel",
    f"/searches/1/runs/{2**31}/model.onnx", f"/searches/{-1}",
])
def test_an_id_outside_its_column_is_422(api_client, auth, path):
    method = "POST" if path.endswith("/cancel") else "GET"
    response = api_client.request(method, f"{API}{path}", headers=auth)
    assert response.status_code == 422, response.text[:300]
    assert response.json()["detail"][0]["loc"][0] == "path"


@pytest.mark.parametrize(("params", "field"), [
    ({"run": 2**31}, "run"), ({"generation": 2**31}, "generation"), ({"offset": 2**63}, "offset"),
    ({"offset": INT32_MAX + 1}, "offset"), ({"limit": 10**30}, "limit"),
])
def test_a_filter_or_page_outside_its_column_is_422(api_client, auth, params, field):
    search_id = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()["id"]
    response = api_client.get(f"{API}/searches/{search_id}/candidates", params=params, headers=auth)
    _assert_422_naming(response, ("query", field))


def test_a_searches_page_past_every_row_is_422_not_500(api_client, auth):
    _assert_422_naming(api_client.get(f"{API}/searches", params={"offset": 2**63}, headers=auth), ("query", "offset"))


# -- non-finite floats ----------------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    '{"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1, "lr": NaN}',
    '{"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1, "lr": Infinity}',
    '{"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1, "lr": 1e400}',
    '{"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1, "flops_multipliers": [NaN]}',
    '{"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1, "flops_multipliers": [-Infinity]}',
])
def test_a_non_finite_number_is_422_with_a_body_that_encodes(api_client, auth, store, text):
    before = row_counts(store.session_factory)
    response = _post_raw(api_client, auth, text)
    assert response.status_code == 422, response.text[:300]
    json.loads(response.text)  # strict JSON: no NaN or Infinity in the answer either
    assert "NaN" not in response.text and "Infinity" not in response.text
    assert row_counts(store.session_factory) == before


# -- strict types ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("changes", "loc"), [
    ({"flops_multipliers": [True]}, ("body", "flops_multipliers")),
    ({"flops_multipliers": ["1"]}, ("body", "flops_multipliers")),
    ({"base_flops": True}, ("body", "base_flops")),
    ({"lr": "0.1"}, ("body", "lr")),
    ({"lr": True}, ("body", "lr")),
    ({"search_space": {"strides": [1, 2.0]}}, ("body", "search_space")),
    ({"search_space": {"strides": [1, True]}}, ("body", "search_space")),
    ({"search_space": {"input_size": {"low": 40.0, "high": 48}}}, ("body", "search_space")),
    ({"search_space": {"even_input_size": 1}}, ("body", "search_space")),
])
def test_a_value_of_the_wrong_type_is_422(api_client, auth, store, changes, loc):
    before = row_counts(store.session_factory)
    _assert_422_naming(api_client.post(f"{API}/searches", json=search_body(**changes), headers=auth), loc)
    assert row_counts(store.session_factory) == before


def test_integer_multipliers_are_still_numbers(api_client, auth):
    response = api_client.post(f"{API}/searches", json=search_body(flops_multipliers=[1, 2]), headers=auth)
    assert response.status_code == 201 and response.json()["flops_multipliers"] == [1.0, 2.0]


# -- searches that could never run ----------------------------------------------------------------
def test_more_children_than_the_start_genome_has_mutations_is_422(api_client, auth, store):
    before = row_counts(store.session_factory)
    errors = _assert_422_naming(api_client.post(f"{API}/searches", json=search_body(children=99), headers=auth),
                                ("body", "children"))
    assert any("distinct" in e["msg"] for e in errors), errors
    assert row_counts(store.session_factory) == before


@pytest.mark.parametrize("changes", [{"base_flops": 1}, {"base_flops": 400_000, "flops_multipliers": [0.25]}])
def test_a_threshold_no_child_fits_is_422_naming_the_multiplier(api_client, auth, store, changes):
    before = row_counts(store.session_factory)
    errors = _assert_422_naming(api_client.post(f"{API}/searches", json=search_body(**changes), headers=auth),
                                ("body", "flops_multipliers"))
    assert any("flops" in e["msg"] for e in errors), errors
    assert row_counts(store.session_factory) == before


# -- bounded work ---------------------------------------------------------------------------------
def test_a_body_over_the_limit_is_413(api_client, auth, store):
    before = row_counts(store.session_factory)
    body = json.dumps(search_body(search_space={"strides": [1, 2] * 1_000_000}))
    response = _post_raw(api_client, auth, body)
    assert response.status_code == 413, response.text[:300]
    assert isinstance(response.json()["detail"], str) and "bytes" in response.json()["detail"]
    assert row_counts(store.session_factory) == before


def test_a_long_list_under_the_body_limit_is_422(api_client, auth):
    response = api_client.post(f"{API}/searches", json=search_body(search_space={"strides": [1, 2] * 5000}),
                               headers=auth)
    _assert_422_naming(response, ("body", "search_space"))
    assert len(response.content) < 4096


def test_a_422_echoes_only_a_short_prefix_of_the_input(api_client, auth):
    response = api_client.post(f"{API}/searches", json=search_body(dataset="x" * 20_000), headers=auth)
    assert response.status_code == 422
    assert len(response.content) < 2048, len(response.content)


def test_a_search_over_the_training_cap_is_422(api_client, auth, store):
    before = row_counts(store.session_factory)
    big = search_body(flops_multipliers=[0.25 + i * 0.15 for i in range(32)], children=10, generations=1000)
    errors = _assert_422_naming(api_client.post(f"{API}/searches", json=big, headers=auth), ("body",))
    assert any("children" in e["msg"] and "cap" in e["msg"] for e in errors), errors
    assert row_counts(store.session_factory) == before


# -- bodies that are not JSON -----------------------------------------------------------------------
@pytest.mark.parametrize("body", [b'{"dataset": "\xff\xfe"}', b"[" * 10_000 + b"]" * 10_000, b"{not json"])
def test_a_body_that_is_not_json_is_422_naming_the_body(api_client, auth, body):
    response = _post_raw(api_client, auth, body)
    assert response.status_code == 422, response.text[:300]
    [error] = response.json()["detail"]
    assert error["loc"][0] == "body" and error["msg"]


@pytest.mark.parametrize("db_url", ["postgresql"], indirect=True)  # SQLite integers are 64-bit anyway
def test_a_search_of_very_wide_blocks_is_recorded_whole(settings, store, auth):
    """70 blocks of 4096 channels: over 2**31 parameters per network, which a 32-bit column cannot hold."""
    from fastapi.testclient import TestClient
    from sqlalchemy import func, select

    from core.db.models import Candidate
    from core.orchestrator import Orchestrator
    from core.queueing import JobQueue, get_queue
    from server.main import create_app

    orchestrator = Orchestrator(store.session_factory, JobQueue(get_queue(settings)))
    wide = {"expand_filters": {"low": 4096, "high": 4096}, "filters": {"low": 4096, "high": 4096},
            "num_blocks": {"low": 70, "high": 70}}
    body = search_body(search_space=wide, base_flops=10**13, flops_multipliers=[0.25], children=2,
                       constraints=["latency"])  # no such network fits a board's memory
    with TestClient(create_app(settings, orchestrator=orchestrator, reconcile=False)) as client:
        response = client.post(f"{API}/searches", json=body, headers=auth)
        assert response.status_code == 201, response.text[:300]
        search = client.get(f"{API}/searches/{response.json()['id']}", headers=auth).json()
    assert search["status"] == "queued" and search["runs"][0]["candidate_counts"]["queued"] == 2
    with store.session_factory() as s:
        assert s.scalar(select(func.max(Candidate.params))) > 2**31


def test_a_generation_over_the_cap_is_422_before_any_work(api_client, auth, store):
    """32 thresholds × 256 children once cost 12-15 s of CPU inside the request; now it is refused at once."""
    before = row_counts(store.session_factory)
    body = search_body(flops_multipliers=[0.25 + i * 0.15 for i in range(32)], children=256, generations=1,
                       search_space={"num_blocks": {"low": 20, "high": 20}})
    errors = _assert_422_naming(api_client.post(f"{API}/searches", json=body, headers=auth), ("body",))
    assert any("per generation" in e["msg"] and "AFFNAS_MAX_GENERATION_CHILDREN" in e["msg"] for e in errors)
    assert row_counts(store.session_factory) == before
