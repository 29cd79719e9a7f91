"""A search's columns: every candidate up to the cap; past it an even sample by id that keeps the whole search's
front and each generation's best, on PostgreSQL and SQLite."""

from __future__ import annotations

import pytest

from server.store.columns import candidate_columns
from testkit.factories import add_generation
from tests.server.api.helpers import API, search_body

RANKED = ("succeeded", "cached")


def _front(columns):
    """The ids on the accuracy–latency front of the succeeded ones, as charts.js's paretoFront draws it."""
    points = sorted((columns.predicted_latency_s[i], -columns.val_accuracy_mean[i], columns.id[i])
                    for i in range(len(columns.id))
                    if columns.status[i] == "succeeded" and columns.val_accuracy_mean[i] is not None)
    front, best = [], float("-inf")
    for _, negative, candidate_id in points:
        if -negative > best:
            front.append(candidate_id)
            best = -negative
    return front


def _bests(columns):
    """Each run's best ranked accuracy of each generation, as charts.js's bestSoFar reads it."""
    bests: dict[tuple[int, int], float] = {}
    for i in range(len(columns.id)):
        if columns.status[i] in RANKED and columns.val_accuracy_mean[i] is not None:
            key = (columns.run[i], columns.generation[i])
            bests[key] = max(bests.get(key, -1.0), columns.val_accuracy_mean[i])
    return bests


@pytest.fixture
def search_id(api_client, auth, store):
    """A search of two runs, 4 and 3 generations of 30 candidates (210, every status)."""
    search = api_client.post(f"{API}/searches", json=search_body(generations=4), headers=auth).json()
    run_a, run_b = (r["id"] for r in search["runs"])
    for run_id, generations in ((run_a, 4), (run_b, 3)):
        for index in range(1, generations + 1):
            add_generation(store.session_factory, run_id, index, 30, seed=run_id * 10 + index)
    return search["id"]


def test_up_to_the_cap_every_candidate_is_sent(store, search_id):
    with store.session_factory() as session:
        columns = candidate_columns(session, search_id, max_points=210)
    assert columns.total == 210 and len(columns.id) == 210 and columns.id == sorted(columns.id)


@pytest.mark.parametrize("max_points", [20, 50])
def test_past_the_cap_a_sample_keeps_the_front_and_each_generations_best(store, search_id, max_points):
    with store.session_factory() as session:
        full = candidate_columns(session, search_id, max_points=10_000)
        sample = candidate_columns(session, search_id, max_points=max_points)
    assert sample.total == full.total == 210
    every = -(-210 // max_points)
    assert set(full.id[::every]) <= set(sample.id), "the even sample by id"
    assert _front(sample) == _front(full) and len(_front(full)) >= 2
    assert _bests(sample) == _bests(full) and len(_bests(full)) == 7
    assert sample.id == sorted(sample.id) and set(sample.id) <= set(full.id)
    assert len(sample.id) <= len(full.id[::every]) + len(_front(full)) + len(_bests(full)) < 210
    at = {candidate_id: i for i, candidate_id in enumerate(full.id)}
    for name in ("run", "generation", "status", "flops", "predicted_latency_s", "val_accuracy_mean", "penalty",
                 "fits_device", "canonical"):
        assert getattr(sample, name) == [getattr(full, name)[at[c]] for c in sample.id], name


def test_the_answer_says_how_many_candidates_the_search_has(api_client, auth, search_id):
    columns = api_client.get(f"{API}/searches/{search_id}/columns", headers=auth).json()
    assert columns["total"] == len(columns["id"]) == 210
