"""The Alembic migrations build exactly the ORM schema on PostgreSQL and SQLite, and revert cleanly."""

from __future__ import annotations

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from core.db.migrate import current_revision, downgrade, head_revision, upgrade
from core.db.models import Base
from core.db.session import make_engine


@pytest.fixture(params=["postgresql", "sqlite"])
def empty_url(request, tmp_path, pg_database_factory):
    """An empty database (no tables at all)."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'empty.sqlite3'}"
    return pg_database_factory("migrations")


def _diff(url):
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            return compare_metadata(context, Base.metadata)
    finally:
        engine.dispose()


def _tables(url):
    engine = make_engine(url)
    try:
        return set(inspect(engine).get_table_names())
    finally:
        engine.dispose()


def test_upgrade_matches_the_orm_and_downgrade_empties(empty_url):
    assert current_revision(empty_url) is None
    upgrade(empty_url)
    assert current_revision(empty_url) == head_revision() == "0001"
    assert _tables(empty_url) == set(Base.metadata.tables) | {"alembic_version"}
    assert _diff(empty_url) == []
    downgrade(empty_url, "base")
    assert current_revision(empty_url) is None
    assert _tables(empty_url) == {"alembic_version"}
    upgrade(empty_url)  # and back up again
    assert _diff(empty_url) == []


def test_the_cycle_of_foreign_keys_exists(empty_url):
    upgrade(empty_url)
    engine = make_engine(empty_url)
    try:
        inspector = inspect(engine)
        run_fks = {fk["constrained_columns"][0]: fk["referred_table"] for fk in inspector.get_foreign_keys("runs")}
        gen_fks = {fk["constrained_columns"][0]: fk["referred_table"]
                   for fk in inspector.get_foreign_keys("generations")}
    finally:
        engine.dispose()
    assert run_fks == {"search_id": "searches", "parent_candidate_id": "candidates",
                       "best_candidate_id": "candidates"}
    assert gen_fks == {"run_id": "runs", "parent_candidate_id": "candidates", "selected_candidate_id": "candidates"}
