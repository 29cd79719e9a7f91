"""A predictor search as the API reports it: each run's predictor record per generation, fallbacks readable."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from core.predictor import MIN_TRAINING_POINTS, MODEL, clear_cache
from core.predictor.training import WHAT
from tests.server.api.helpers import API, search_body
from tests.support.planning import drive
from tests.support.predicting import learnable_result

PREDICTED = {"predictor": True, "flops_multipliers": [1.0], "children": 4, "strategy": "random"}


@pytest.fixture(autouse=True)
def fresh_fits() -> Iterator[None]:
    clear_cache()
    yield
    clear_cache()


def _run(client, auth, store, **changes):
    response = client.post(f"{API}/searches", json=search_body(**changes), headers=auth)
    assert response.status_code == 201, response.text
    drive(store.session_factory, response.json()["id"], learnable_result)
    search = client.get(f"{API}/searches/{response.json()['id']}", headers=auth)
    assert search.status_code == 200, search.text
    return search.json()


def test_a_fallback_is_read_in_the_runs_record(api_client, auth, store):
    search = _run(api_client, auth, store, **PREDICTED)
    assert search["predictor"] is True
    [run] = search["runs"]
    assert [g["generation"] for g in run["predictor"]] == [1, 2]
    first = run["predictor"][0]
    assert first == {"generation": 1, "model": None, "fitted_on": 0, "ranked_by": None, "proposed": 4, "trained": 4,
                     "explored": 0, "fallback": f"0 {WHAT}, at least {MIN_TRAINING_POINTS} needed",
                     "summary": f"predictor: 0 {WHAT}, at least {MIN_TRAINING_POINTS} needed; the strategy's own "
                                "proposals were trained"}
    assert run["predictor"][1]["fitted_on"] == 4  # its own first generation, still too few
    candidates = api_client.get(f"{API}/searches/{search['id']}/candidates", headers=auth).json()["items"]
    assert candidates and all(c["predicted_accuracy"] is None for c in candidates)


def test_a_ranked_generation_says_what_it_was_fitted_on_and_what_it_trained(api_client, auth, store):
    plain = _run(api_client, auth, store, strategy="random", children=5)  # the team's history: 20 trained networks
    assert [run["predictor"] for run in plain["runs"]] == [[], []]  # no predictor, no record
    search = _run(api_client, auth, store, **PREDICTED)
    [run] = search["runs"]
    first = run["predictor"][0]
    assert (first["model"], first["fallback"], first["proposed"], first["trained"], first["explored"]) == (
        MODEL, None, 16, 4, 1)
    assert first["fitted_on"] >= MIN_TRAINING_POINTS
    assert first["summary"] == (f"predictor: {MODEL} fitted on {first['fitted_on']} distinct trained networks ranked "
                                "16 proposals by predicted accuracy; trained the 3 ranked best and 1 drawn at random "
                                "from the rest")
    candidates = api_client.get(f"{API}/searches/{search['id']}/candidates", headers=auth).json()["items"]
    trained = [c for c in candidates if c["slot"] is not None]
    assert len(trained) == 8 and all(0 <= c["predicted_accuracy"] <= 1 for c in trained)
