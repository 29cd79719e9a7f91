"""A search's counts, progress and budget (one aggregate by run and status) equal a recount of its rows, one search
and several, on PostgreSQL and SQLite."""

from __future__ import annotations

import pytest
from sqlalchemy import select, update

from core.db.models import Candidate
from core.states import BARRIER_DONE, CandidateStatus
from testkit.factories import add_generation
from tests.server.api.helpers import API, search_body


def _recount(store, search_id):
    """What the summary says, counted row by row in Python."""
    with store.session_factory() as session:
        rows = session.execute(select(Candidate.run_id, Candidate.status, Candidate.slot, Candidate.images_trained,
                                      Candidate.train_seconds).where(Candidate.search_id == search_id)).all()
    counts: dict[int, dict[str, int]] = {}
    for run_id, status, *_ in rows:
        per_run = counts.setdefault(run_id, {s.value: 0 for s in CandidateStatus})
        per_run[status] += 1
    trained = [r for r in rows if r.status == CandidateStatus.SUCCEEDED]
    return {
        "counts": counts,
        "children_done": sum(1 for r in rows if r.slot is not None and r.status in BARRIER_DONE),
        "budget": {"children_trained": len(trained), "images_trained": sum(r.images_trained or 0 for r in trained),
                   "train_seconds": sum(r.train_seconds or 0.0 for r in trained)},
    }


@pytest.fixture
def searches(api_client, auth, store):
    """Two searches of two runs each, with candidates of every status (rejected ones without a slot), some with
    images trained; the second search smaller."""
    ids = []
    for seed, sizes in ((1, (14, 9, 7)), (2, (5, 3, 0))):
        search = api_client.post(f"{API}/searches", json=search_body(seed=seed), headers=auth).json()
        run_a, run_b = (r["id"] for r in search["runs"][:2])
        for run_id, index, n in ((run_a, 1, sizes[0]), (run_a, 2, sizes[1]), (run_b, 1, sizes[2])):
            if n:
                add_generation(store.session_factory, run_id, index, n, seed=seed * 10 + index)
        ids.append(search["id"])
    with store.session_factory.begin() as session:  # images for some trained and some untrained rows
        session.execute(update(Candidate).where(Candidate.id % 3 == 0).values(images_trained=Candidate.id * 800))
    return ids


def test_get_search_counts_progress_and_budget_equal_a_recount(api_client, auth, store, searches):
    for search_id in searches:
        view = api_client.get(f"{API}/searches/{search_id}", headers=auth).json()
        expected = _recount(store, search_id)
        assert {run["id"]: run["candidate_counts"] for run in view["runs"] if run["id"] in expected["counts"]} == (
            expected["counts"])
        assert all(sum(run["candidate_counts"].values()) == 0 for run in view["runs"]
                   if run["id"] not in expected["counts"])
        assert view["progress"]["children_done"] == expected["children_done"]
        budget = view["budget"]
        assert (budget["children_trained"], budget["images_trained"]) == (
            expected["budget"]["children_trained"], expected["budget"]["images_trained"])
        assert budget["train_seconds"] == pytest.approx(expected["budget"]["train_seconds"])
        assert expected["budget"]["images_trained"] > 0 and expected["children_done"] > 0


def test_the_list_gives_each_search_its_own_progress_and_budget(api_client, auth, store, searches):
    listed = {s["id"]: s for s in api_client.get(f"{API}/searches", headers=auth).json()["items"]}
    for search_id in searches:
        expected = _recount(store, search_id)
        assert listed[search_id]["progress"]["children_done"] == expected["children_done"]
        assert listed[search_id]["budget"]["children_trained"] == expected["budget"]["children_trained"]
        assert listed[search_id]["budget"]["images_trained"] == expected["budget"]["images_trained"]
        assert listed[search_id]["budget"]["train_seconds"] == pytest.approx(expected["budget"]["train_seconds"])
    assert listed[searches[0]]["progress"]["children_done"] != listed[searches[1]]["progress"]["children_done"]
