"""Engines and sessions: one engine per database URL in a process, transactions as context managers.

PostgreSQL URLs without a driver (``postgresql://``, ``postgres://``) are given the psycopg 3
driver. SQLite connections enforce foreign keys, use WAL and wait for locks (the API server,
the workers and the command line share the file).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

from core.settings import Settings

SQLITE_BUSY_TIMEOUT_MS = 30_000
"""How long a SQLite connection waits for another process's write lock."""


def normalize_url(url: str) -> str:
    """``url`` with the psycopg 3 driver named for PostgreSQL (SQLAlchemy would pick psycopg2)."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix):]
    return url


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.close()


def make_engine(url: str) -> Engine:
    """A new engine for ``url`` (prefer :func:`get_engine`, which shares one per URL)."""
    url = normalize_url(url)
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    connect_args = {"options": f"-c idle_in_transaction_session_timeout={_POOL['idle_in_transaction_ms']}"} \
        if _POOL["idle_in_transaction_ms"] else {}
    return create_engine(url, pool_pre_ping=True, pool_size=_POOL["size"], max_overflow=_POOL["overflow"],
                         connect_args=connect_args)


POOL_SIZE, MAX_OVERFLOW = 10, 20
"""PostgreSQL connections a process keeps open, and how many more it may open at once (the API's threads)."""
WORKER_POOL_SIZE, WORKER_MAX_OVERFLOW = 1, 1
"""A worker's: its job and its heartbeat thread use at most two connections at once, and it keeps one open. With
the API's pool, 64 workers kept two each (128) and PostgreSQL's default ``max_connections`` (100) refused the
rest; now they keep about 64 (BENCHMARKS.md, *The orchestration at scale*)."""
WORKER_IDLE_IN_TRANSACTION_MS = 60_000
"""A worker's PostgreSQL sessions end when they sit this long inside a transaction: a worker whose network went away
mid-transaction would otherwise hold its row locks until the server notices the dead peer (TCP's timeouts: hours),
and the reconciler could not retry its child (``tests/e2e/test_netns.py`` cuts a link at such a moment). A worker's
transactions last milliseconds to seconds."""
_POOL = {"size": POOL_SIZE, "overflow": MAX_OVERFLOW, "idle_in_transaction_ms": 0}


def use_worker_pool() -> None:
    """Make this process's PostgreSQL engines from now on keep :data:`WORKER_POOL_SIZE` connections and end a session
    idle in a transaction after :data:`WORKER_IDLE_IN_TRANSACTION_MS` (``affnas worker``, before its first engine)."""
    _POOL.update(size=WORKER_POOL_SIZE, overflow=WORKER_MAX_OVERFLOW,
                 idle_in_transaction_ms=WORKER_IDLE_IN_TRANSACTION_MS)


_ENGINES: dict[str, Engine] = {}
_MAKERS: dict[str, sessionmaker[Session]] = {}
_LOCK = threading.Lock()


def get_engine(url: str) -> Engine:
    """The process-wide engine for ``url``."""
    with _LOCK:
        if url not in _ENGINES:
            _ENGINES[url] = make_engine(url)
        return _ENGINES[url]


def sessionmaker_for(url: str) -> sessionmaker[Session]:
    """The process-wide session factory for ``url`` (``expire_on_commit=False``)."""
    engine = get_engine(url)
    with _LOCK:
        if url not in _MAKERS:
            _MAKERS[url] = sessionmaker(bind=engine, expire_on_commit=False)
        return _MAKERS[url]


def session_factory_for(settings: Settings) -> sessionmaker[Session]:
    """Sessions on the configured database."""
    return sessionmaker_for(settings.resolved_database_url)


@contextmanager
def transaction(settings: Settings) -> Iterator[Session]:
    """A session in one transaction: committed when the block ends, rolled back if it raises."""
    with session_factory_for(settings).begin() as session:
        yield session


def dispose_engines(url: str | None = None) -> None:
    """Close the pooled connections of ``url``'s engine (every engine when None) and forget it."""
    with _LOCK:
        urls = [url] if url is not None else list(_ENGINES)
        for key in urls:
            engine = _ENGINES.pop(key, None)
            _MAKERS.pop(key, None)
            if engine is not None:
                engine.dispose()
