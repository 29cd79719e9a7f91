"""How many PostgreSQL connections a process's engine keeps: the API's pool, and a worker's smaller one."""

from __future__ import annotations

import pytest
from sqlalchemy import QueuePool, text
from sqlalchemy.exc import TimeoutError as PoolTimeout

from core.db import session


def test_a_worker_keeps_one_connection_and_opens_at_most_two(pg_session_url, monkeypatch):
    monkeypatch.setattr(session, "_POOL", dict(session._POOL))
    api = session.make_engine(pg_session_url)
    session.use_worker_pool()
    worker = session.make_engine(pg_session_url)
    assert isinstance(api.pool, QueuePool) and isinstance(worker.pool, QueuePool)
    worker.pool._timeout = 0.5  # a third connection waits this long, then fails
    try:
        assert api.pool.size() == session.POOL_SIZE == 10
        assert worker.pool.size() == session.WORKER_POOL_SIZE == 1
        with worker.connect() as job, worker.connect() as heartbeat:
            assert job.execute(text("SELECT 1")).scalar() == heartbeat.execute(text("SELECT 1")).scalar() == 1
            with pytest.raises(PoolTimeout):
                worker.connect()
        assert worker.pool.checkedin() == 1  # the second one was closed, not kept
    finally:
        api.dispose()
        worker.dispose()


def test_a_workers_session_idle_in_a_transaction_is_ended_by_the_server(pg_session_url, monkeypatch):
    """A worker cut off mid-transaction must not hold its row locks until TCP gives up: the server ends the
    session after WORKER_IDLE_IN_TRANSACTION_MS; the API's sessions have no such limit."""
    monkeypatch.setattr(session, "_POOL", dict(session._POOL))
    api = session.make_engine(pg_session_url)
    session.use_worker_pool()
    worker = session.make_engine(pg_session_url)
    try:
        setting = text("SELECT setting FROM pg_settings WHERE name = 'idle_in_transaction_session_timeout'")  # in ms
        with worker.connect() as c:
            assert c.execute(setting).scalar() == str(session.WORKER_IDLE_IN_TRANSACTION_MS)
        with api.connect() as c:
            assert c.execute(setting).scalar() == "0"
    finally:
        api.dispose()
        worker.dispose()
