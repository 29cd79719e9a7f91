"""The API answers a whole search with the same bytes as before the core refactor (timestamps masked).

The search is driven through the planner with stand-in results that depend on each
child's genome only (:func:`tests.support.planning.hashed_result`); ``golden/api_answers.json`` was recorded before the
state, recipe and planner were rewritten.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.server.api.helpers import API
from tests.support.golden import check_golden
from tests.support.planning import PINNED_SEARCH, PINNED_WORKER, drive, hashed_result

GOLDEN = Path(__file__).with_name("golden")


def test_the_api_answers_the_same_bytes(api_client, auth, store):
    answers: dict[str, Any] = {}
    submitted = api_client.post(f"{API}/searches", json=PINNED_SEARCH, headers=auth)
    answers["POST /searches"] = [submitted.status_code, submitted.json()]
    search_id = submitted.json()["id"]
    drive(store.session_factory, search_id, hashed_result, PINNED_WORKER)
    for label, path, params in [
        ("GET /searches/{id}", f"/searches/{search_id}", {}),
        ("GET /searches", "/searches", {}),
        ("GET candidates", f"/searches/{search_id}/candidates", {"limit": 500}),
        ("GET candidates sorted", f"/searches/{search_id}/candidates",
         {"status": ["succeeded", "cached"], "sort": "-val_accuracy.mean", "limit": 5, "offset": 1}),
        ("GET candidates rejected", f"/searches/{search_id}/candidates", {"status": "rejected", "run": 1}),
        ("GET /datasets", "/datasets", {}),
        ("GET unknown search", "/searches/999", {}),
        ("GET bad sort", f"/searches/{search_id}/candidates", {"sort": "nope"}),
        ("GET bad limit", "/searches", {"limit": 0}),
        ("GET artifact of no run", f"/searches/{search_id}/runs/999/model.onnx", {}),
    ]:
        response = api_client.get(f"{API}{path}", params=params, headers=auth)
        answers[label] = [response.status_code, response.json()]
    cancelled = api_client.post(f"{API}/searches/{search_id}/cancel", headers=auth)
    answers["POST cancel finished"] = [cancelled.status_code, cancelled.json()]
    bad = api_client.post(f"{API}/searches", json={**PINNED_SEARCH, "children": 0, "flops_multipliers": [9]},
                          headers=auth)
    answers["POST bad search"] = [bad.status_code, bad.json()]
    unauthorized = api_client.get(f"{API}/searches")
    answers["GET no key"] = [unauthorized.status_code, unauthorized.json()]
    check_golden(GOLDEN / "api_answers.json", answers)
