"""Adding a strategy is one module (issue 21's acceptance): a throwaway one, registered by
:mod:`tests.core.throwaway_strategy` alone, is accepted by the API over HTTP, listed in the
OpenAPI document, run by the planner and stored by PostgreSQL; nothing else names it.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError

from core.db.models import Candidate, Search
from core.states import SearchStatus
from server.dashboard.vocabulary import vocabulary
from server.store import Store
from tests.core import throwaway_strategy
from tests.support.planning import drive, hashed_result

API = "/api/v1"
BODY = {"dataset": "synthetic", "flops_multipliers": [1.0], "generations": 2, "children": 2, "epochs": 1}


@pytest.fixture
def throwaway() -> Iterator[None]:
    with throwaway_strategy.registered():
        yield


@pytest.mark.parametrize("db_url", ["postgresql"], indirect=True)
def test_a_strategy_of_one_module_is_accepted_documented_run_and_stored(throwaway, api_client, auth,
                                                                        store: Store) -> None:
    schemas = api_client.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["SearchRequest"]["properties"]["strategy"]["enum"] == ["evolution", "random", "aging",
                                                                          "throwaway", "nsga2"]
    assert "throwaway" in schemas["SearchRequest"]["properties"]["strategy"]["description"]

    refused = api_client.post(f"{API}/searches", headers=auth, json={**BODY, "strategy": "throwaway",
                                                                     "inherit": True})
    assert refused.status_code == 422 and "a throwaway draw has no parent" in refused.text

    response = api_client.post(f"{API}/searches", headers=auth, json={**BODY, "strategy": "throwaway"})
    assert response.status_code == 201, response.text
    created = response.json()
    assert (created["strategy"], created["population"], created["sample_size"]) == ("throwaway", None, None)

    drive(store.session_factory, created["id"], hashed_result)
    with store.session_factory() as s:
        search = s.get_one(Search, created["id"])
        assert (search.status, search.strategy) == (SearchStatus.SUCCEEDED, "throwaway")
        children = s.scalars(select(Candidate).where(Candidate.search_id == search.id,
                                                     Candidate.slot.is_not(None))).all()
        assert len(children) == 2 * 2 and {c.mutation for c in children} == {throwaway_strategy.ACTION}
    assert api_client.get(f"{API}/searches/{created['id']}", headers=auth).json()["strategy"] == "throwaway"
    strategies = {s["name"]: s for s in vocabulary()["strategies"]}  # the dashboard's
    assert strategies["throwaway"] == {"name": "throwaway", "title": throwaway_strategy.Throwaway.title,
                                       "mutates": False, "parameters": []}


def test_without_its_module_the_name_is_refused(api_client, auth) -> None:
    response = api_client.post(f"{API}/searches", headers=auth, json={**BODY, "strategy": "throwaway"})
    assert response.status_code == 422
    assert response.json()["detail"][0]["msg"] == "Input should be 'evolution', 'random', 'aging' or 'nsga2'"
    enum = api_client.get("/openapi.json").json()["components"]["schemas"]["SearchRequest"]["properties"][
        "strategy"]["enum"]
    assert enum == ["evolution", "random", "aging", "nsga2"]


def test_the_database_checks_the_form_of_a_name_not_the_list(throwaway, api_client, auth, store: Store) -> None:
    """A registered name needs no migration; a value that cannot be a name is refused by the CHECK itself
    (on PostgreSQL and on SQLite)."""
    sid = api_client.post(f"{API}/searches", headers=auth, json=BODY).json()["id"]
    for column in ("strategy", "mutation_reach", "fidelity", "precision"):
        with store.session_factory() as s:
            s.execute(update(Search).where(Search.id == sid).values({column: "throwaway"}))
            s.flush()  # a name of the right form: accepted
            with pytest.raises(IntegrityError, match=f"ck_searches_{column}"):
                s.execute(update(Search).where(Search.id == sid).values({column: "Not a name"}))
            s.rollback()
