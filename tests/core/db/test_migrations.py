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
    assert current_revision(empty_url) == head_revision() == "0003"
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


def test_0002_widens_params_and_keeps_the_rows(empty_url):
    """A database at 0001 with a candidate upgrades to 64-bit params, its row intact; and back down."""
    from sqlalchemy import text

    upgrade(empty_url, "0001")
    engine = make_engine(empty_url)
    try:
        with engine.begin() as c:
            c.execute(text("INSERT INTO teams (id, name, created_at) VALUES (1, 't', CURRENT_TIMESTAMP)"))
            c.execute(text("INSERT INTO datasets (id, name, kind, options, created_at) "
                           "VALUES (1, 'synthetic', 'synthetic', '{}', CURRENT_TIMESTAMP)"))
            c.execute(text("INSERT INTO device_profiles (id, name, seconds_per_mflop, intercept_s, sram_bytes, "
                           "flash_bytes) VALUES (1, 'd', 0.054, 0.2648, 327680, 1048576)"))
            c.execute(text("INSERT INTO searches (id, team_id, dataset_id, device_id, status, base_flops, "
                           "flops_multipliers, generations, children, epochs, seed, recipe, search_space, request, "
                           "created_at) VALUES (1, 1, 1, 1, 'queued', 1, '[1]', 1, 1, 1, 0, '{}', '{}', '{}', "
                           "CURRENT_TIMESTAMP)"))
            c.execute(text("INSERT INTO runs (id, search_id, multiplier, flops_threshold, status, generation, "
                           "created_at) VALUES (1, 1, 1.0, 1, 'queued', 0, CURRENT_TIMESTAMP)"))
            c.execute(text("INSERT INTO generations (id, run_id, \"index\", status, attempts, created_at) "
                           "VALUES (1, 1, 1, 'open', 1, CURRENT_TIMESTAMP)"))
            c.execute(text("INSERT INTO candidates (id, search_id, run_id, generation_id, generation, genome, "
                           "canonical, hash, status, flops, params, predicted_latency_s, flash_bytes, "
                           "peak_ram_bytes, fits_device, attempts, created_at) VALUES (1, 1, 1, 1, 1, '{}', 'c', "
                           "'h', 'queued', 10, 1234, 0.3, 4936, 100, true, 0, CURRENT_TIMESTAMP)"))
        upgrade(empty_url)
        assert _diff(empty_url) == []
        with engine.begin() as c:
            assert c.execute(text("SELECT params FROM candidates WHERE id = 1")).scalar() == 1234
            c.execute(text("UPDATE candidates SET params = :p WHERE id = 1"), {"p": 5 * 2**31})
            assert c.execute(text("SELECT params FROM candidates WHERE id = 1")).scalar() == 5 * 2**31
            c.execute(text("UPDATE candidates SET params = 1234 WHERE id = 1"))
        downgrade(empty_url, "0001")
        with engine.begin() as c:
            assert c.execute(text("SELECT params FROM candidates WHERE id = 1")).scalar() == 1234
    finally:
        engine.dispose()
