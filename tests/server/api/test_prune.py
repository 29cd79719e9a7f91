"""``prune`` over HTTP: refused with halving (422 naming the field), and a pruned child as the API reports it."""

from __future__ import annotations

from core import planner
from core.orchestrator import in_transaction
from tests.core.test_planner_pruning import HOPELESS, TRAINED, beat_with, curve_result
from tests.server.api.helpers import API, row_counts, search_body
from tests.support.planning import claim


def test_prune_with_halving_is_refused_naming_prune(api_client, auth, store, orchestrator):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/searches", json=search_body(prune=True, fidelity="halving"), headers=auth)
    assert response.status_code == 422, response.text
    (error,) = response.json()["detail"]
    assert error["loc"][-1] == "prune" and "fidelity 'halving' already stops children early" in error["msg"], error
    assert row_counts(store.session_factory) == before and orchestrator.started == []
    assert api_client.post(f"{API}/searches", json=search_body(fidelity="halving"), headers=auth).status_code == 201


def test_a_pruned_child_is_reported_pruned_with_its_reason_and_never_the_best(api_client, auth, store):
    response = api_client.post(f"{API}/searches", headers=auth, json=search_body(
        prune=True, flops_multipliers=[1.0], generations=1, children=3, epochs=4))
    assert response.status_code == 201, response.text
    search = response.json()
    assert search["prune"] is True and search["fidelity"] == "full"
    factory = store.session_factory
    best, hopeless, _ = in_transaction(factory, lambda s: planner.start_search(s, search["id"]))
    assert claim(factory, best) and claim(factory, hopeless)
    in_transaction(factory, lambda s: planner.finish(s, best, curve_result(TRAINED)))
    reason = beat_with(factory, hopeless, search["id"], HOPELESS).prune_reason
    assert reason is not None
    in_transaction(factory, lambda s: planner.finish(s, hopeless, curve_result(HOPELESS, reason, penalty=0.01)))
    page = api_client.get(f"{API}/searches/{search['id']}/candidates", headers=auth).json()
    by_id = {c["id"]: c for c in page["items"]}
    pruned, trained = by_id[hopeless.target_id], by_id[best.target_id]
    assert (pruned["status"], pruned["pruned"], pruned["prune_reason"]) == ("succeeded", True, reason)
    assert (pruned["fully_trained"], pruned["epochs_run"]) == (False, 2)
    assert (trained["pruned"], trained["prune_reason"], trained["fully_trained"]) == (False, None, True)
    run = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["runs"][0]
    # the generation is still open (its third child untrained): the best so far is the lowest penalty fully trained;
    # the pruned child's penalty is lower, yet it is not the best
    assert run["best"]["id"] == best.target_id
