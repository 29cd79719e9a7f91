"""The real services the tests and benchmarks talk to, and how a test run takes its own share of them.

PostgreSQL on 127.0.0.1:5432 (trust auth, user ``postgres``) and Redis on 6379 must be
running (``scripts/services`` starts them). ``AFFNAS_TEST_PG_ADMIN_URL`` and
``AFFNAS_TEST_REDIS`` say where they are instead. Every test run (and every end-to-end
stack) creates databases of its own with unique names and drops them afterwards, and
claims a Redis database number of its own, flushing it before and after.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from core.ports import free_port
from testkit.waiting import wait_until

PG_ADMIN_URL = os.environ.get("AFFNAS_TEST_PG_ADMIN_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
"""A URL with the right to create and drop databases."""
REDIS_SERVER = os.environ.get("AFFNAS_TEST_REDIS", "redis://127.0.0.1:6379")
"""The Redis server, without a database number."""
REDIS_CLAIM_KEY = "affnas:test-claim"
REDIS_CLAIM_TTL_S = 2 * 3600
REDIS_DBS = range(1, 16)


def _pg_admin_execute(sql: str) -> None:
    from sqlalchemy import create_engine, text

    engine = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as connection:
            connection.execute(text(sql))
    finally:
        engine.dispose()


def create_database(tag: str) -> tuple[str, str]:
    """An empty PostgreSQL database ``affnas_test_<pid>_<tag>_<random>``: its name and SQLAlchemy URL."""
    from sqlalchemy.engine import make_url

    name = f"affnas_test_{os.getpid()}_{tag}_{secrets.token_hex(4)}"
    _pg_admin_execute(f'CREATE DATABASE "{name}"')
    return name, make_url(PG_ADMIN_URL).set(database=name).render_as_string(hide_password=False)


def drop_database(name: str) -> None:
    _pg_admin_execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def redis_url(db: int) -> str:
    return f"{REDIS_SERVER}/{db}"


def flush_redis(db: int, claim: str) -> None:
    """Empty Redis database ``db``, keeping its claim."""
    from redis import Redis

    with Redis.from_url(redis_url(db)) as client:
        client.flushdb()
        client.set(REDIS_CLAIM_KEY, claim, ex=REDIS_CLAIM_TTL_S)


@contextmanager
def claimed_redis_db() -> Iterator[int]:
    """A Redis database number no other test run holds, empty; flushed and released at the end.

    A claim is a key with an expiry, so a run that died leaves its database to the next
    after :data:`REDIS_CLAIM_TTL_S`.
    """
    from redis import Redis

    claim = f"{os.getpid()}-{uuid.uuid4().hex}"
    for db in REDIS_DBS:
        with Redis.from_url(redis_url(db)) as client:
            if not client.set(REDIS_CLAIM_KEY, claim, nx=True, ex=REDIS_CLAIM_TTL_S):
                continue
            client.flushdb()
            client.set(REDIS_CLAIM_KEY, claim, ex=REDIS_CLAIM_TTL_S)
        try:
            yield db
        finally:
            with Redis.from_url(redis_url(db)) as client:
                client.flushdb()
        return
    raise RuntimeError(f"every Redis database {REDIS_DBS.start}..{REDIS_DBS.stop - 1} on {REDIS_SERVER} is claimed")


def redis_claim(db: int) -> str:
    """The claim held on Redis database ``db`` (to keep it across a flush)."""
    from redis import Redis

    with Redis.from_url(redis_url(db)) as client:
        value = client.get(REDIS_CLAIM_KEY)
    return value.decode() if value else "claimed"


class RedisProcess:
    """A Redis server of a test's own on a free loopback port, with no persistence: killed, its data is gone."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.port = free_port()
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self, timeout_s: float = 20.0) -> None:
        from redis import Redis
        from redis.exceptions import ConnectionError as RedisConnectionError

        binary = shutil.which("redis-server")
        if binary is None:
            raise RuntimeError("redis-server is not installed (scripts/services needs it too)")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [binary, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no",
             "--dir", str(self.directory)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

        def answers() -> bool:
            if self.proc is not None and self.proc.poll() is not None:
                raise RuntimeError(f"redis-server on port {self.port} exited with status {self.proc.returncode}")
            with Redis.from_url(self.url) as client:
                return bool(client.ping())

        wait_until(answers, f"redis-server on port {self.port} did not start", timeout_s,
                   retry_on=(RedisConnectionError,))

    def kill(self) -> None:
        """SIGKILL: the server and everything it held are gone."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=20)


@contextmanager
def redis_process(directory: Path) -> Iterator[RedisProcess]:
    server = RedisProcess(directory)
    server.start()
    try:
        yield server
    finally:
        server.kill()
