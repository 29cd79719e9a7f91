"""POST /searches with ``start`` and ``warm_start``: what is refused (422 naming the field, nothing written) and what
a run reports of where it started (``runs[].started_from``), on PostgreSQL and SQLite."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from core import planner
from core.db.models import Candidate, Run, Search
from core.orchestrator import in_transaction
from search_space.constraints import Limits
from search_space.devices import STM32F746G_DISCO
from search_space.space import SearchSpace
from search_space.starts import sampled_parent
from tests.server.api.helpers import API, row_counts, search_body


@pytest.mark.parametrize(("changes", "field", "message"), [
    ({"strategy": "random", "start": "sampled"}, "start",
     "sampled with strategy random: random samples the whole space at every generation: it has no first parent or "
     "population to start from"),
    ({"strategy": "random", "warm_start": True}, "warm_start", "strategy random: random samples the whole space"),
    ({"start": "largest"}, "start", "Input should be 'minimal' or 'sampled'"),
    ({"warm_start": "yes"}, "warm_start", "Input should be a valid boolean"),
])
def test_a_start_that_does_not_go_with_the_strategy_is_refused(api_client, auth, store, changes, field,
                                                              message) -> None:
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/searches", headers=auth, json=search_body(**changes))
    assert response.status_code == 422, response.text
    errors = response.json()["detail"]
    assert any(message in e["msg"] and e["loc"][-1] == field for e in errors), errors
    assert row_counts(store.session_factory) == before  # nothing half-written


@pytest.mark.parametrize("strategy", [{}, {"strategy": "aging", "population": 4}, {"objective": "pareto"}])
def test_a_sampled_start_that_finds_no_network_near_the_threshold_is_refused(api_client, auth, store,
                                                                            strategy) -> None:
    """Some network fits under the threshold (the minimal start is admitted), but hardly a uniform draw does."""
    body = search_body(flops_multipliers=[1.0], base_flops=400_000, children=2, **strategy)
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/searches", headers=auth, json={**body, "start": "sampled"})
    assert response.status_code == 422, response.text
    [error] = response.json()["detail"]
    assert error["loc"] == ["body", "start"]
    assert error["msg"].startswith("Value error, sampled: ") or error["msg"].startswith("sampled: "), error
    assert "use start minimal" in error["msg"] and "random draws of the space" in error["msg"]
    assert row_counts(store.session_factory) == before
    assert api_client.post(f"{API}/searches", headers=auth, json=body).status_code == 201


def test_runs_report_where_they_started(api_client, auth, store) -> None:
    plain = api_client.post(f"{API}/searches", headers=auth, json=search_body(start="sampled"))
    assert plain.status_code == 201, plain.text
    assert plain.json()["start"] == "sampled" and plain.json()["warm_start"] is False
    assert [run["started_from"] for run in plain.json()["runs"]] == [None, None]
    warm = api_client.post(f"{API}/searches", headers=auth, json=search_body(warm_start=True))
    assert warm.status_code == 201, warm.text
    in_transaction(store.session_factory, lambda s: planner.start_search(s, warm.json()["id"]))
    created = api_client.get(f"{API}/searches/{warm.json()['id']}", headers=auth).json()
    # the team's first search: no earlier candidate qualified, recorded as an empty start
    assert [run["started_from"] for run in created["runs"]] == [[], []]


def test_a_sampled_evolution_childs_page_names_the_sampled_parent(api_client, auth, store) -> None:
    created = api_client.post(f"{API}/searches", headers=auth, json=search_body(start="sampled",
                                                                             flops_multipliers=[2.0])).json()
    in_transaction(store.session_factory, lambda s: planner.start_search(s, created["id"]))
    with store.session_factory() as s:
        search = s.get_one(Search, created["id"])
        run = s.scalars(select(Run).where(Run.search_id == search.id)).one()
        limits = Limits.on(STM32F746G_DISCO, run.flops_threshold, search.precision, search.constraints)
        parent = sampled_parent(SearchSpace(), limits, search.seed, run.multiplier)
        child = s.scalars(select(Candidate).where(Candidate.run_id == run.id, Candidate.slot == 0)).one()
    assert parent is not None
    detail = api_client.get(f"{API}/searches/{search.id}/candidates/{child.id}", headers=auth).json()
    assert detail["parent"] is None and detail["parent_canonical"] == parent.canonical()
