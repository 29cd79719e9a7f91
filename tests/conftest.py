"""Shared fixtures: real PostgreSQL, SQLite and Redis stores, settings, and an API client.

- PostgreSQL: one database per test session, named ``affnas_test_<pid>_main_<random>``, migrated
  with the project's Alembic scripts and dropped at the end; every test that asks for it
  gets it emptied first (``TRUNCATE``), so tests see a fresh, migrated database. A test must
  not leave a transaction open past its end (the next TRUNCATE waits up to 15 s for it).
  ``pg_database_factory`` makes extra empty databases, dropped at the end of the session.
- SQLite: a migrated template file per session, copied into each test's ``tmp_path``.
- Redis: a database number (1..15) of the server on 127.0.0.1:6379 claimed for the session
  (so concurrent test runs do not share one), flushed before and after each test.
- ``settings``, ``store``, ``api_client``: built on ``db_url``, so tests using them run on both
  backends. ``orchestrator`` is a recording stand-in; override it to run the real one.

Where the services are and how a run takes its share of them: :mod:`testkit.services`.
"""

from __future__ import annotations

import os
import shutil
import sys
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from testkit import services

ONE_THREAD = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "TF_NUM_INTRAOP_THREADS")
"""Set to 1 for this process and what it starts, before torch or TensorFlow loads: one thread per test process.

A worker trains on one thread (``core.settings.Settings.torch_threads``); a test process that trains or
converts in-process would otherwise take a thread per core, and two test processes (or a test and the
workers it started) then oversubscribe the cores: a forward-and-backward test ran 12 times slower so on
this project's two-core host. A variable already set is kept.
"""
for _variable in ONE_THREAD:
    os.environ.setdefault(_variable, "1")

if TYPE_CHECKING:
    from fastapi.testclient import TestClient

    from core.settings import Settings
    from server.store import Store
    from tests.support.doubles import RecordingOrchestrator


# -- PostgreSQL ------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def pg_database_factory() -> Iterator[Callable[[str], str]]:
    """``make(tag)`` creates an empty PostgreSQL database ``affnas_test_<pid>_<tag>_<random>``; its URL.

    Every database made is dropped at the end of the session (together: each DROP DATABASE
    forces a checkpoint, and the later ones are cheap).
    """
    from core.db.session import dispose_engines

    created: list[str] = []

    def make(tag: str) -> str:
        name, url = services.create_database(tag)
        created.append(name)
        return url

    try:
        yield make
    finally:
        dispose_engines()
        for name in created:
            services.drop_database(name)


@pytest.fixture(scope="session")
def pg_session_url(pg_database_factory: Callable[[str], str]) -> str:
    """URL of this session's migrated PostgreSQL database (shared by every test; see ``pg_url``)."""
    from core.db.migrate import upgrade

    url = pg_database_factory("main")
    upgrade(url)
    return url


def truncate_all(url: str) -> None:
    """Empty every table of the migrated database at ``url`` (ids restart at 1)."""
    from sqlalchemy import text

    from core.db.models import Base
    from core.db.session import get_engine

    tables = ", ".join(f'"{t.name}"' for t in Base.metadata.sorted_tables)
    with get_engine(url).begin() as connection:
        connection.execute(text("SET LOCAL lock_timeout = '15s'"))
        connection.execute(text(f"TRUNCATE {tables} RESTART IDENTITY CASCADE"))


@pytest.fixture
def pg_url(pg_session_url: str) -> str:
    """A migrated, empty PostgreSQL database for this test (the session's database, truncated)."""
    truncate_all(pg_session_url)
    return pg_session_url


# -- SQLite ----------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def _sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from core.db.migrate import upgrade

    path = tmp_path_factory.mktemp("sqlite-template") / "affnas.sqlite3"
    upgrade(f"sqlite:///{path}")
    return path


@pytest.fixture
def sqlite_url(_sqlite_template: Path, tmp_path: Path) -> Iterator[str]:
    """A migrated, empty SQLite database in a file under this test's ``tmp_path``."""
    from core.db.session import dispose_engines

    path = tmp_path / "affnas.sqlite3"
    shutil.copyfile(_sqlite_template, path)
    url = f"sqlite:///{path}"
    yield url
    dispose_engines(url)


@pytest.fixture(params=["postgresql", "sqlite"])
def db_url(request: pytest.FixtureRequest) -> str:
    """A fresh migrated database URL; tests using it run once on PostgreSQL and once on SQLite."""
    fixture = "pg_url" if request.param == "postgresql" else "sqlite_url"
    url: str = request.getfixturevalue(fixture)
    return url


# -- Redis -----------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def _redis_db() -> Iterator[int]:
    with services.claimed_redis_db() as db:
        yield db


@pytest.fixture
def redis_url(_redis_db: int) -> Iterator[str]:
    """A Redis database of its own for this test session, flushed before and after each test."""
    claim = services.redis_claim(_redis_db)
    services.flush_redis(_redis_db, claim)
    yield services.redis_url(_redis_db)
    services.flush_redis(_redis_db, claim)


# -- settings, store, app --------------------------------------------------------------------
@pytest.fixture
def settings(tmp_path: Path, db_url: str, redis_url: str) -> Settings:
    """``Settings`` on a tmp data dir, this test's database (both backends) and Redis database."""
    from core.settings import Settings

    return Settings(data_dir=tmp_path / "data", database_url=db_url, redis_url=redis_url)


@pytest.fixture
def store(settings: Settings) -> Store:
    """The API's repository on ``settings``' database."""
    from core.db.session import session_factory_for
    from server.store import Store

    return Store(session_factory_for(settings))


@pytest.fixture
def orchestrator(store: Store) -> RecordingOrchestrator:
    """A recording stand-in for the orchestrator (override this fixture to run the real one)."""
    from tests.support.doubles import RecordingOrchestrator

    return RecordingOrchestrator(store)


@pytest.fixture
def api_client(settings: Settings, orchestrator: Any) -> Iterator[TestClient]:
    """A FastAPI ``TestClient`` on ``create_app(settings, orchestrator)``."""
    from fastapi.testclient import TestClient

    from server.main import create_app

    with TestClient(create_app(settings, orchestrator=orchestrator)) as client:
        yield client


@pytest.fixture
def team_key(store: Store) -> str:
    """The API key of a new team (unique name per test)."""
    _, key = store.create_team(f"team-{uuid.uuid4().hex[:8]}")
    return key


@pytest.fixture
def auth(team_key: str) -> dict[str, str]:
    """Request headers carrying ``team_key`` as the bearer token."""
    return {"Authorization": f"Bearer {team_key}"}


# -- Browser tests ---------------------------------------------------------------------------
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Tests marked ``browser`` skip with one line when Chromium is missing, unless it is required.

    ``scripts/test`` sets ``AFFNAS_REQUIRE_BROWSER=1``: there the browser fixture fails instead.
    """
    from testkit import browser

    reason = browser.missing()
    if reason is None or browser.required():
        return
    for item in items:
        if item.get_closest_marker("browser") is not None:
            item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture(autouse=True)
def _absl_writes_to_the_real_stderr() -> Iterator[None]:
    """Point absl's log handler at the process's own stderr after every test that loaded it (TensorFlow does).

    absl's handler keeps the ``sys.stderr`` of the moment it was made, here a capture of pytest's, and closes that
    stream when it is closed itself, as ``logging.config.dictConfig`` closes every handler: a later test that
    configures logging then closed pytest's capture, and the run ended without its report.
    """
    yield
    absl_logging = sys.modules.get("absl.logging")
    if absl_logging is not None:
        absl_logging.get_absl_handler().python_handler.stream = sys.__stderr__


@pytest.fixture(autouse=True)
def _torch_keeps_one_thread() -> Iterator[None]:
    """After a test that set torch's thread count (the worker's code does, from its settings), back to one."""
    yield
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != 1:
        torch.set_num_threads(1)
