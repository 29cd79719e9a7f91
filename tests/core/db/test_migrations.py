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
    assert current_revision(empty_url) == head_revision() == "0017"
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


def _seed_0003(c):
    """A search at revision 0003 whose run and generation point at its candidate, which has a final model."""
    from sqlalchemy import text

    c.execute(text("INSERT INTO teams (id, name, created_at) VALUES (1, 't', CURRENT_TIMESTAMP)"))
    c.execute(text("INSERT INTO datasets (id, name, kind, options, created_at) "
                   "VALUES (1, 'synthetic', 'synthetic', '{}', CURRENT_TIMESTAMP)"))
    c.execute(text("INSERT INTO device_profiles (id, name, seconds_per_mflop, intercept_s, sram_bytes, flash_bytes) "
                   "VALUES (1, 'stm32f746g-disco', 0.054, 0.2648, 327680, 1048576)"))
    c.execute(text("INSERT INTO searches (id, team_id, dataset_id, device_id, status, base_flops, flops_multipliers, "
                   "generations, children, epochs, seed, recipe, search_space, request, created_at) VALUES (1, 1, 1, "
                   "1, 'succeeded', 1, '[1]', 1, 1, 1, 0, '{}', '{}', '{}', CURRENT_TIMESTAMP)"))
    c.execute(text("INSERT INTO runs (id, search_id, multiplier, flops_threshold, status, generation, created_at) "
                   "VALUES (1, 1, 1.0, 777000, 'succeeded', 1, CURRENT_TIMESTAMP)"))
    c.execute(text("INSERT INTO generations (id, run_id, \"index\", status, attempts, created_at) "
                   "VALUES (1, 1, 1, 'closed', 1, CURRENT_TIMESTAMP)"))
    c.execute(text("INSERT INTO candidates (id, search_id, run_id, generation_id, generation, genome, canonical, "
                   "hash, status, flops, params, predicted_latency_s, flash_bytes, peak_ram_bytes, fits_device, "
                   "attempts, cached_from_id, created_at) VALUES (1, 1, 1, 1, 1, '{}', 'c', 'h', 'succeeded', 10, "
                   "1234, 0.3, 4936, 100, true, 0, NULL, CURRENT_TIMESTAMP)"))
    c.execute(text("INSERT INTO candidates (id, search_id, run_id, generation_id, generation, genome, canonical, "
                   "hash, status, flops, params, predicted_latency_s, flash_bytes, peak_ram_bytes, fits_device, "
                   "attempts, cached_from_id, created_at) VALUES (2, 1, 1, 1, 1, '{}', 'c', 'h', 'cached', 10, "
                   "1234, 0.3, 4936, 100, true, 0, 1, CURRENT_TIMESTAMP)"))
    c.execute(text("UPDATE runs SET best_candidate_id = 1, parent_candidate_id = 1 WHERE id = 1"))
    c.execute(text("UPDATE generations SET selected_candidate_id = 1 WHERE id = 1"))
    c.execute(text("INSERT INTO final_models (id, run_id, candidate_id, status, attempts, created_at) "
                   "VALUES (1, 1, 1, 'succeeded', 1, CURRENT_TIMESTAMP)"))


def _references(c):
    from sqlalchemy import text

    return (c.execute(text("SELECT best_candidate_id, parent_candidate_id FROM runs")).one(),
            c.execute(text("SELECT selected_candidate_id FROM generations")).scalar(),
            c.execute(text("SELECT cached_from_id FROM candidates WHERE id = 2")).scalar(),
            c.execute(text("SELECT candidate_id FROM final_models")).scalar(),
            c.execute(text("SELECT device_id FROM searches")).scalar())


def test_0004_gives_profiles_teams_and_candidates_their_judges(empty_url):
    """A database at 0003 with a finished search upgrades with every row and reference intact, the candidates
    judged by their search's device and run's threshold; team profiles share names across teams, not within
    one or with a built-in; downgrading refuses while team profiles exist, then restores 0003."""
    from sqlalchemy import text
    from sqlalchemy.exc import IntegrityError

    upgrade(empty_url, "0003")
    engine = make_engine(empty_url)
    try:
        with engine.begin() as c:
            _seed_0003(c)
            before = _references(c)
        upgrade(empty_url)
        assert _diff(empty_url) == []
        with engine.begin() as c:
            assert _references(c) == before
            assert c.execute(text("SELECT device_profile_id, flops_threshold FROM candidates ORDER BY id")).all() == [
                (1, 777000), (1, 777000)]
            assert c.execute(text("SELECT team_id, measurements FROM device_profiles")).one() == (None, None)
            c.execute(text("INSERT INTO teams (id, name, created_at) VALUES (2, 'u', CURRENT_TIMESTAMP)"))
            for row_id, team in [(10, 1), (11, 2)]:
                c.execute(text("INSERT INTO device_profiles (id, team_id, name, seconds_per_mflop, intercept_s, "
                               "sram_bytes, flash_bytes) VALUES (:i, :t, 'myboard', 0.1, 0.1, 1, 1)"),
                          {"i": row_id, "t": team})
        for row_id, team, name in [(12, 1, "myboard"), (13, None, "stm32f746g-disco")]:
            with pytest.raises(IntegrityError), engine.begin() as c:
                c.execute(text("INSERT INTO device_profiles (id, team_id, name, seconds_per_mflop, intercept_s, "
                               "sram_bytes, flash_bytes) VALUES (:i, :t, :n, 0.1, 0.1, 1, 1)"),
                          {"i": row_id, "t": team, "n": name})
        downgrade(empty_url, "0004")
        with pytest.raises(RuntimeError, match="2 team profile"):
            downgrade(empty_url, "0003")
        assert current_revision(empty_url) == "0004"
        with engine.begin() as c:
            c.execute(text("DELETE FROM device_profiles WHERE team_id IS NOT NULL"))
        downgrade(empty_url, "0003")
        assert current_revision(empty_url) == "0003"
        with engine.begin() as c:
            assert _references(c) == before
            assert "device_profile_id" not in {col["name"] for col in inspect(c).get_columns("candidates")}
            assert "team_id" not in {col["name"] for col in inspect(c).get_columns("device_profiles")}
        with pytest.raises(IntegrityError), engine.begin() as c:
            c.execute(text("INSERT INTO device_profiles (id, name, seconds_per_mflop, intercept_s, sram_bytes, "
                           "flash_bytes) VALUES (14, 'stm32f746g-disco', 0.1, 0.1, 1, 1)"))
    finally:
        engine.dispose()


def test_0011_judges_existing_searches_as_they_were_judged(empty_url):
    """A search recorded before 0011 gets precision fp32 and constraints ["latency"] (Flops alone, float32 memory);
    its candidates no predicted arena or file; the precision's form is checked; downgrading restores 0010."""
    import json

    from sqlalchemy import text
    from sqlalchemy.exc import IntegrityError

    upgrade(empty_url, "0003")
    engine = make_engine(empty_url)
    try:
        with engine.begin() as c:
            _seed_0003(c)
            before = _references(c)
        upgrade(empty_url, "0010")
        upgrade(empty_url)
        assert _diff(empty_url) == []
        with engine.begin() as c:
            assert _references(c) == before
            precision, constraints = c.execute(text("SELECT precision, constraints FROM searches")).one()
            assert (precision, json.loads(constraints) if isinstance(constraints, str) else constraints) == (
                "fp32", ["latency"])
            assert c.execute(text("SELECT predicted_arena_bytes, predicted_tflite_bytes, fits_device FROM candidates "
                                  "ORDER BY id")).all() == [(None, None, True), (None, None, True)]
        with pytest.raises(IntegrityError), engine.begin() as c:
            c.execute(text("UPDATE searches SET precision = 'FP-32'"))
        downgrade(empty_url, "0010")
        with engine.begin() as c:
            assert _references(c) == before
            assert "precision" not in {col["name"] for col in inspect(c).get_columns("searches")}
            assert "predicted_arena_bytes" not in {col["name"] for col in inspect(c).get_columns("candidates")}
    finally:
        engine.dispose()


def test_0012_gives_existing_searches_the_threshold_objective_and_runs_room_for_several_finals(empty_url):
    """A search recorded before 0012 is a threshold search; an unfinished final training's job is renamed by the
    final model's id (a finished one's is kept); the objective's form is checked; a run may then hold one final
    model per candidate, not two of one candidate; downgrading refuses while a pareto search or a run with two
    final models exists, then restores 0011 with the jobs named by their run again."""
    from sqlalchemy import text
    from sqlalchemy.exc import IntegrityError

    upgrade(empty_url, "0003")
    engine = make_engine(empty_url)
    try:
        with engine.begin() as c:
            _seed_0003(c)
            c.execute(text("UPDATE final_models SET id = 7, status = 'running', attempts = 1, "
                           "job_id = 'affnas-final-1-a1'"))
            before = _references(c)
        upgrade(empty_url, "0011")
        upgrade(empty_url)
        assert _diff(empty_url) == []
        with engine.begin() as c:
            assert _references(c) == before
            assert c.execute(text("SELECT objective FROM searches")).scalar() == "threshold"
            assert c.execute(text("SELECT job_id FROM final_models")).scalar() == "affnas-final-7-a1"
        with pytest.raises(IntegrityError), engine.begin() as c:
            c.execute(text("UPDATE searches SET objective = 'Pareto front'"))
        with pytest.raises(IntegrityError), engine.begin() as c:  # one final model per candidate of a run
            c.execute(text("INSERT INTO final_models (id, run_id, candidate_id, status, attempts, created_at) "
                           "VALUES (8, 1, 1, 'queued', 0, CURRENT_TIMESTAMP)"))
        with engine.begin() as c:
            c.execute(text("INSERT INTO final_models (id, run_id, candidate_id, status, attempts, job_id, "
                           "created_at) VALUES (8, 1, 2, 'succeeded', 0, 'affnas-final-8-a0', CURRENT_TIMESTAMP)"))
            c.execute(text("UPDATE searches SET objective = 'pareto'"))
        with pytest.raises(RuntimeError, match=r"1 search.* and 1 run"):
            downgrade(empty_url, "0011")
        with engine.begin() as c:
            c.execute(text("UPDATE searches SET objective = 'threshold'"))
        with pytest.raises(RuntimeError, match=r"0 search.* and 1 run"):
            downgrade(empty_url, "0011")
        # PostgreSQL rolls the whole failed downgrade back; SQLite keeps the steps before the one that refused
        assert current_revision(empty_url) == (head_revision() if empty_url.startswith("postgresql") else "0012")
        with engine.begin() as c:
            c.execute(text("DELETE FROM final_models WHERE id = 8"))
        downgrade(empty_url, "0011")
        with engine.begin() as c:
            assert _references(c) == before
            assert "objective" not in {col["name"] for col in inspect(c).get_columns("searches")}
            assert c.execute(text("SELECT job_id FROM final_models")).scalar() == "affnas-final-1-a1"
        with pytest.raises(IntegrityError), engine.begin() as c:  # one final model per run again
            c.execute(text("INSERT INTO final_models (id, run_id, candidate_id, status, attempts, created_at) "
                           "VALUES (9, 1, 2, 'queued', 0, CURRENT_TIMESTAMP)"))
    finally:
        engine.dispose()


def test_0015_marks_every_existing_search_and_candidate_as_trained_for_real(empty_url):
    """Rows recorded before 0015 were trained for real: ``simulated`` false (server default, NOT NULL); a new row
    without the column given is false too; downgrading drops the column and keeps the rows."""
    from sqlalchemy import text
    from sqlalchemy.exc import IntegrityError

    upgrade(empty_url, "0003")
    engine = make_engine(empty_url)
    try:
        with engine.begin() as c:
            _seed_0003(c)
            before = _references(c)
        upgrade(empty_url, "0014")
        upgrade(empty_url)
        assert _diff(empty_url) == []
        with engine.begin() as c:
            assert _references(c) == before
            assert c.execute(text("SELECT simulated FROM searches")).all() == [(False,)]
            assert c.execute(text("SELECT simulated FROM candidates ORDER BY id")).all() == [(False,), (False,)]
        with pytest.raises(IntegrityError), engine.begin() as c:
            c.execute(text("UPDATE candidates SET simulated = NULL"))
        downgrade(empty_url, "0014")
        with engine.begin() as c:
            assert _references(c) == before
            for table in ("searches", "candidates"):
                assert "simulated" not in {col["name"] for col in inspect(c).get_columns(table)}
    finally:
        engine.dispose()


def _included(c, index):
    from sqlalchemy import text

    return c.execute(text(
        "SELECT array_agg(a.attname ORDER BY k.n) FROM pg_index i CROSS JOIN LATERAL unnest(i.indkey) WITH ORDINALITY "
        "AS k(attnum, n) JOIN pg_attribute a ON a.attrelid = i.indrelid AND a.attnum = k.attnum "
        "WHERE i.indexrelid = CAST(:index AS regclass) AND k.n > i.indnkeyatts"), {"index": index}).scalar()


def test_0016_makes_the_search_status_index_cover_the_summary_on_postgresql(empty_url):
    """PostgreSQL: the ``(search_id, status)`` index carries the columns a search's summary and a filtered page
    read, and a search's budget is then answered from the index alone; downgrading gives the plain index back.
    SQLite keeps the plain index throughout."""
    from sqlalchemy import text

    upgrade(empty_url, "0015")
    upgrade(empty_url, "0016")
    engine = make_engine(empty_url)
    try:
        with engine.begin() as c:
            names = {ix["name"] for ix in inspect(c).get_indexes("candidates")}
            assert "ix_candidates_search_id_status" in names
            if not empty_url.startswith("postgresql"):
                return
            assert _included(c, "ix_candidates_search_id_status") == [
                "id", "run_id", "slot", "penalty", "val_acc_mean", "images_trained", "train_seconds"]
            c.execute(text("SET LOCAL enable_seqscan = off"))
            plan = "\n".join(r[0] for r in c.execute(text(
                "EXPLAIN SELECT count(*), sum(images_trained), sum(train_seconds) FROM candidates "
                "WHERE search_id = 1 AND status = 'succeeded'")))
            assert "Index Only Scan using ix_candidates_search_id_status" in plan, plan
        downgrade(empty_url, "0015")
        with engine.begin() as c:
            assert _included(c, "ix_candidates_search_id_status") is None
    finally:
        engine.dispose()


PAGE_ORDER_INDEXES = ("ix_candidates_search_id_run_id_status", "ix_candidates_search_id_status_id",
                      "ix_candidates_search_id_status_accuracy", "ix_candidates_search_id_accuracy",
                      "ix_candidates_search_id_status_penalty_id")


def _plan(c, sql):
    from sqlalchemy import text

    explain = "EXPLAIN " if c.dialect.name == "postgresql" else "EXPLAIN QUERY PLAN "
    return "\n".join(str(row[-1]) for row in c.execute(text(explain + sql)))


PAGES = (  # pages as server.store.candidates asks for them
    "SELECT id FROM candidates WHERE search_id = 1 AND status IN ('succeeded') "
    "ORDER BY val_acc_mean DESC NULLS LAST, id LIMIT 50 OFFSET 500",
    "SELECT id FROM candidates WHERE search_id = 1 ORDER BY val_acc_mean DESC NULLS LAST, id LIMIT 50",
    "SELECT id FROM candidates WHERE search_id = 1 AND status IN ('succeeded') ORDER BY id LIMIT 50 OFFSET 500",
    "SELECT id FROM candidates WHERE search_id = 1 AND status IN ('succeeded') "
    "ORDER BY penalty NULLS LAST, id LIMIT 50 OFFSET 500",
)
SUMMARY = ("SELECT search_id, run_id, status, count(*), count(slot), coalesce(sum(images_trained), 0), "
           "coalesce(sum(train_seconds), 0.0) FROM candidates WHERE search_id IN (1) "
           "GROUP BY search_id, run_id, status")


def _sorts(c, sql):
    """Whether the plan of ``sql`` sorts (PostgreSQL: a Sort node; SQLite: a temporary B-tree for the order)."""
    from sqlalchemy import text

    if c.dialect.name == "postgresql":
        c.execute(text("SET LOCAL enable_seqscan = off"))
        c.execute(text("SET LOCAL enable_bitmapscan = off"))
    plan = _plan(c, sql)
    return "Sort" in plan or "TEMP B-TREE" in plan


def test_0017_holds_the_pages_and_the_summary_in_their_order(empty_url):
    """Both backends: the pages of the common orders read an index in order at 0017 (the most accurate first
    sorted at 0016; the others could read an index in order filtering out the other statuses); PostgreSQL:
    the search's summary is one index-only aggregate in the index's order (no hash, no sort), and the
    ``(search_id, id)`` index carries what a huge search's columns sample reads. Downgrading gives 0016's back."""
    upgrade(empty_url, "0016")
    engine = make_engine(empty_url)
    postgresql = empty_url.startswith("postgresql")
    try:
        with engine.begin() as c:
            assert all(_sorts(c, sql) for sql in PAGES[:2]), "the most accurate first had no index in its order"
        engine.dispose()  # SQLite: a connection kept from before the upgrade may reuse its statements' old plans
        upgrade(empty_url, "0017")
        assert _diff(empty_url) == []
        with engine.begin() as c:
            names = {ix["name"] for ix in inspect(c).get_indexes("candidates")}
            assert set(PAGE_ORDER_INDEXES) <= names and "ix_candidates_search_id_status" not in names
            for sql in PAGES:
                assert not _sorts(c, sql), _plan(c, sql)
            if postgresql:
                plan = _plan(c, SUMMARY)
                assert "Index Only Scan using ix_candidates_search_id_run_id_status" in plan, plan
                assert "GroupAggregate" in plan and "HashAggregate" not in plan and "Sort" not in plan, plan
                assert _included(c, "ix_candidates_search_id_run_id_status") == [
                    "slot", "images_trained", "train_seconds"]
                assert _included(c, "ix_candidates_search_id_id") == [
                    "run_id", "generation", "status", "predicted_latency_s", "val_acc_mean"]
        downgrade(empty_url, "0016")
        with engine.begin() as c:
            names = {ix["name"] for ix in inspect(c).get_indexes("candidates")}
            assert not set(PAGE_ORDER_INDEXES) & names
            assert {"ix_candidates_search_id_status", "ix_candidates_search_id_id"} <= names
            if postgresql:
                assert _included(c, "ix_candidates_search_id_status") == [
                    "id", "run_id", "slot", "penalty", "val_acc_mean", "images_trained", "train_seconds"]
                assert _included(c, "ix_candidates_search_id_id") is None
    finally:
        engine.dispose()
