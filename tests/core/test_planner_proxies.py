"""A child's zero-cost proxies travel with its result into its row, and a cached child copies them (both backends)."""

from __future__ import annotations

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.db.models import Candidate
from core.orchestrator import in_transaction
from server.store import Store
from server.views import candidate_out
from tests.support.planning import make_search, run_child, stand_in_result

PROXIES = {"synflow": 1.5e25, "naswot": None}
"""A result's proxies: synflow scored, naswot failed (null)."""


@pytest.fixture
def factory(store: Store) -> sessionmaker[Session]:
    return store.session_factory


def test_a_trained_child_records_its_proxies_and_a_cached_one_copies_them(store: Store,
                                                                          factory: sessionmaker[Session]) -> None:
    first = make_search(store, flops_multipliers=[1.0], generations=1)
    jobs = in_transaction(factory, lambda s: planner.start_search(s, first))
    for job in jobs:
        run_child(factory, job, stand_in_result(0.25).model_copy(update={"proxies": PROXIES}))
    second = make_search(store, flops_multipliers=[1.0], generations=1)
    in_transaction(factory, lambda s: planner.start_search(s, second))
    with factory() as s:
        trained = s.scalars(select(Candidate).where(Candidate.search_id == first, Candidate.job_id.is_not(None))).all()
        cached = s.scalars(select(Candidate).where(Candidate.search_id == second)).all()
        assert len(trained) == len(jobs) and {c.status for c in trained} == {"succeeded"}
        assert all(c.proxies == PROXIES for c in trained)
        assert {c.status for c in cached} == {"cached"} and all(c.proxies == PROXIES for c in cached)
        assert candidate_out(trained[0], {}).proxies == PROXIES


def test_a_child_trained_without_proxies_reports_none(store: Store, factory: sessionmaker[Session]) -> None:
    sid = make_search(store, flops_multipliers=[1.0], generations=1)
    job = in_transaction(factory, lambda s: planner.start_search(s, sid))[0]
    run_child(factory, job, 0.25)
    with factory() as s:
        row = s.get_one(Candidate, job.target_id)
        assert row.status == "succeeded" and row.proxies is None and candidate_out(row, {}).proxies is None
