"""The schema makes duplicates impossible and keeps timestamps in UTC, on both backends."""

from __future__ import annotations

import re
from datetime import UTC, datetime, timedelta, timezone

import pytest
from sqlalchemy import inspect, select
from sqlalchemy.exc import IntegrityError

from core.datasets.catalog import BUILTIN
from core.db.models import Candidate, Generation, Run, Team
from core.db.session import make_engine
from core.orchestrator import create_search
from core.states import CandidateStatus, FinalStatus, GenerationStatus, RunStatus, SearchStatus
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.submission import new_search
from testkit.factories import add_generation, candidate_rows


@pytest.fixture
def run_id(store):
    team, _ = store.create_team("constraints")
    request = SearchRequest(dataset="synthetic", flops_multipliers=[1.0], generations=1, children=2, epochs=1)
    search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    with store.session_factory() as session:
        return session.scalar(select(Run.id).where(Run.search_id == search_id))


def test_one_row_per_generation_slot(store, run_id):
    import random

    add_generation(store.session_factory, run_id, 1, 2)
    with store.session_factory() as session:
        generation = session.scalar(select(Generation).where(Generation.run_id == run_id))
        run = session.get_one(Run, run_id)
    row = candidate_rows(run.search_id, run_id, generation.id, 1, 1, random.Random(5))[0]
    row["slot"] = 0
    with pytest.raises(IntegrityError), store.session_factory.begin() as session:
        session.add(Candidate(**row))
    row["slot"], row["status"] = None, "rejected"
    with store.session_factory.begin() as session:  # NULL slots (rejected children) never collide
        session.add_all([Candidate(**row), Candidate(**dict(row))])


def test_one_generation_per_index_and_one_run_per_multiplier(store, run_id):
    with pytest.raises(IntegrityError), store.session_factory.begin() as session:
        session.add_all([Generation(run_id=run_id, index=1), Generation(run_id=run_id, index=1)])
    with store.session_factory() as session:
        search_id = session.get_one(Run, run_id).search_id
    with pytest.raises(IntegrityError), store.session_factory.begin() as session:
        session.add(Run(search_id=search_id, multiplier=1.0, flops_threshold=1))


def test_status_values_are_checked(store, run_id):
    with pytest.raises(IntegrityError), store.session_factory.begin() as session:
        session.add(Run(search_id=1, multiplier=2.0, flops_threshold=1, status="paused"))


def test_timestamps_come_back_aware_utc(store):
    local = datetime(2026, 3, 1, 12, 0, tzinfo=timezone(timedelta(hours=2)))
    with store.session_factory.begin() as session:
        session.add(Team(name="tz", created_at=local))
    with store.session_factory() as session:
        created = session.scalar(select(Team.created_at).where(Team.name == "tz"))
    assert created == local and created.tzinfo is not None and created.utcoffset() == timedelta(0)
    assert created.tzinfo == UTC


def test_naive_timestamps_are_refused(store):
    with pytest.raises(Exception, match="timezone-aware"), store.session_factory.begin() as session:
        session.add(Team(name="naive", created_at=datetime(2026, 1, 1)))


STATUS_ENUMS = {"searches": SearchStatus, "runs": RunStatus, "generations": GenerationStatus,
                "candidates": CandidateStatus, "final_models": FinalStatus}


def test_the_migrations_status_checks_hold_exactly_the_enums_values(db_url):
    """The CHECK constraints Alembic created (not the ORM's) allow exactly the state vocabulary, in its order."""
    engine = make_engine(db_url)
    try:
        inspector = inspect(engine)
        found = {}
        for table in STATUS_ENUMS:
            [check] = [c for c in inspector.get_check_constraints(table) if c["name"] == f"ck_{table}_status"]
            found[table] = re.findall(r"'([a-z_]+)'", check["sqltext"])
    finally:
        engine.dispose()
    assert found == {table: [member.value for member in enum] for table, enum in STATUS_ENUMS.items()}
