"""GET /searches/{id}/candidates: filters, sort on every key, pagination, the item shape."""

from __future__ import annotations

import itertools

import pytest

from server.store.candidates import SORT_COLUMNS
from testkit.factories import add_generation
from tests.server.api.helpers import API, search_body

ITEM_FIELDS = {
    "id", "run", "generation", "slot", "genome", "canonical", "hash", "status", "mutation", "flops", "params",
    "predicted_latency_s", "flash_bytes", "peak_ram_bytes", "predicted_arena_bytes", "predicted_tflite_bytes",
    "fits_device", "judged_by", "rejection_reason",
    "val_accuracy", "val_miou", "val_loss", "penalty", "epochs_run", "train_seconds", "rung", "epochs_target",
    "fully_trained", "inherited", "predicted_accuracy", "proxies", "pruned", "prune_reason", "simulated", "worker",
    "progress",
    "cached_from", "error", "created_at", "started_at", "finished_at", "heartbeat_at",
}


@pytest.fixture
def seeded(api_client, auth, store):
    """A search with two runs: run A has generations 1 and 2 (14 + 7 candidates), run B generation 1 (7)."""
    search = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()
    run_a, run_b = (r["id"] for r in search["runs"])
    add_generation(store.session_factory, run_a, 1, 14, seed=1)
    add_generation(store.session_factory, run_a, 2, 7, seed=2)
    add_generation(store.session_factory, run_b, 1, 7, seed=3)
    return search["id"], run_a, run_b


def _page(client, auth, search_id, **params):
    response = client.get(f"{API}/searches/{search_id}/candidates", params=params, headers=auth)
    assert response.status_code == 200, response.text
    return response.json()


def test_default_page_is_everything_by_id(api_client, auth, seeded):
    search_id, run_a, _ = seeded
    page = _page(api_client, auth, search_id)
    assert (page["total"], page["limit"], page["offset"]) == (28, 50, 0)
    ids = [c["id"] for c in page["items"]]
    assert ids == sorted(ids) and len(ids) == 28
    item = page["items"][0]
    assert set(item) == ITEM_FIELDS
    assert item["run"] == run_a and item["generation"] == 1 and item["status"] == "succeeded"
    assert set(item["val_accuracy"]) == {"background", "grasp", "dont_grasp", "mean"}
    assert len(item["hash"]) == 16 and item["canonical"].startswith("i")
    running = next(c for c in page["items"] if c["status"] == "running")
    assert running["progress"] == {"epoch": 1, "loss": 0.5}
    rejected = next(c for c in page["items"] if c["status"] == "rejected")
    assert rejected["slot"] is None and rejected["val_accuracy"] is None and rejected["rejection_reason"]


def test_pagination_covers_every_candidate_once(api_client, auth, seeded):
    search_id = seeded[0]
    seen = []
    for offset in range(0, 30, 8):
        page = _page(api_client, auth, search_id, limit=8, offset=offset, sort="-flops")
        assert page["total"] == 28 and page["offset"] == offset
        seen += [c["id"] for c in page["items"]]
    assert len(seen) == 28 == len(set(seen))
    beyond = _page(api_client, auth, search_id, offset=100)
    assert beyond["items"] == [] and beyond["total"] == 28
    assert _page(api_client, auth, search_id, limit=28)["total"] == 28
    assert _page(api_client, auth, search_id, limit=27, offset=1)["total"] == 28
    assert _page(api_client, auth, search_id, status="queued", offset=0)["total"] == 4


def test_filters(api_client, auth, seeded):
    search_id, run_a, run_b = seeded
    assert _page(api_client, auth, search_id, run=run_b)["total"] == 7
    assert _page(api_client, auth, search_id, run=run_a, generation=2)["total"] == 7
    assert _page(api_client, auth, search_id, generation=1)["total"] == 21
    succeeded = _page(api_client, auth, search_id, status="succeeded")
    assert succeeded["total"] == 8 and {c["status"] for c in succeeded["items"]} == {"succeeded"}
    both = _page(api_client, auth, search_id, status=["rejected", "cached"], run=run_a)
    assert both["total"] == 6
    assert _page(api_client, auth, search_id, run=999)["total"] == 0


def _key(item, field):
    if field.startswith("val_accuracy."):
        acc = item["val_accuracy"]
        return None if acc is None else acc[field.split(".")[1]]
    return item[field]


def test_sort_by_every_key_nulls_last_ties_by_id(api_client, auth, seeded):
    search_id = seeded[0]
    for field, descending in itertools.product(SORT_COLUMNS, (False, True)):
        sort = ("-" if descending else "") + field
        items = _page(api_client, auth, search_id, sort=sort, limit=500)["items"]
        assert len(items) == 28
        values = [_key(c, field) for c in items]
        present = [v for v in values if v is not None]
        assert values[: len(present)] == present, f"{sort}: missing values sort last"
        assert present == sorted(present, reverse=descending), sort
        for a, b in itertools.pairwise(items):
            if _key(a, field) == _key(b, field) and field != "id":
                assert a["id"] < b["id"], f"{sort}: ties are broken by id"


@pytest.mark.parametrize(
    ("params", "field"),
    [({"sort": "bogus"}, "sort"), ({"sort": "--flops"}, "sort"), ({"status": "cancelled"}, "status"),
     ({"limit": 501}, "limit"), ({"limit": 0}, "limit"), ({"offset": -1}, "offset"),
     ({"run": "x"}, "run"), ({"generation": -1}, "generation")],
)
def test_bad_query_is_422_naming_the_parameter(api_client, auth, seeded, params, field):
    response = api_client.get(f"{API}/searches/{seeded[0]}/candidates", params=params, headers=auth)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert any(e["loc"][:2] == ["query", field] for e in detail), detail


def test_unknown_search_is_404(api_client, auth):
    response = api_client.get(f"{API}/searches/12345/candidates", headers=auth)
    assert response.status_code == 404
    assert response.json() == {"detail": "search 12345 not found"}


def test_columns_hold_every_candidate_of_the_search_in_one_answer(api_client, auth, seeded, store):
    search_id, run_a, run_b = seeded
    columns = api_client.get(f"{API}/searches/{search_id}/columns", headers=auth).json()
    assert set(columns) == {"id", "run", "generation", "status", "flops", "predicted_latency_s",
                            "val_accuracy_mean", "penalty", "fits_device", "canonical", "total"}
    assert columns.pop("total") == 28
    assert {len(values) for values in columns.values()} == {28}
    assert columns["id"] == sorted(columns["id"])
    page = _page(api_client, auth, search_id, limit=500)["items"]
    by_id = {c["id"]: c for c in page}
    for i, cid in enumerate(columns["id"]):
        c = by_id[cid]
        assert (columns["run"][i], columns["status"][i], columns["flops"][i], columns["canonical"][i]) == (
            c["run"], c["status"], c["flops"], c["canonical"])
        mean = (c["val_accuracy"] or {}).get("mean")
        assert columns["val_accuracy_mean"][i] == (pytest.approx(mean) if mean is not None else None)
    assert "rejected" in columns["status"] and set(columns["run"]) == {run_a, run_b}


def test_columns_and_a_candidate_of_another_team_are_404(api_client, auth, seeded, store):
    search_id = seeded[0]
    _, other_key = store.create_team("peekers")
    other = {"Authorization": f"Bearer {other_key}"}
    first = _page(api_client, auth, search_id)["items"][0]["id"]
    assert api_client.get(f"{API}/searches/{search_id}/columns", headers=other).status_code == 404
    assert api_client.get(f"{API}/searches/{search_id}/candidates/{first}", headers=other).status_code == 404
    assert api_client.get(f"{API}/searches/{search_id}/candidates/{10**6}", headers=auth).status_code == 404


def test_a_candidate_in_full_names_its_parent_network_and_device(api_client, auth, store):
    from tests.support.planning import PINNED_SEARCH, drive, hashed_result

    search_id = api_client.post(f"{API}/searches", json=PINNED_SEARCH, headers=auth).json()["id"]
    drive(store.session_factory, search_id, hashed_result)
    search = api_client.get(f"{API}/searches/{search_id}", headers=auth).json()
    run = search["runs"][0]
    second = _page(api_client, auth, search_id, run=run["id"], generation=2)["items"][0]
    detail = api_client.get(f"{API}/searches/{search_id}/candidates/{second['id']}", headers=auth).json()
    assert {k: detail[k] for k in second} == second  # every field of the list item, the same
    first_generation = _page(api_client, auth, search_id, run=run["id"], generation=1, limit=50)["items"]
    parent = next(c for c in first_generation if c["id"] == detail["parent"])
    assert detail["parent_canonical"] == parent["canonical"]
    net = detail["network"]
    assert net["input_size"] == second["genome"]["input_size"] and len(net["blocks"]) == len(second["genome"]["blocks"])
    assert net["blocks"][net["low_tap"] + 1]["stride"] == 2 and net["high_tap"] == len(net["blocks"]) - 1
    assert net["mask_size"] == -(-net["input_size"] // 2)
    assert detail["device"] == {"name": "stm32f746g-disco", "seconds_per_mflop": 0.054, "intercept_s": 0.2648,
                                "sram_bytes": 320 * 1024, "flash_bytes": 1024 * 1024}
    start = _page(api_client, auth, search_id, run=run["id"], generation=1)["items"][0]
    start_detail = api_client.get(f"{API}/searches/{search_id}/candidates/{start['id']}", headers=auth).json()
    assert start_detail["parent"] is None and start_detail["parent_canonical"].startswith("i32_h4/")
