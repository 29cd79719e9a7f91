"""A real affnas stack for end-to-end tests and benchmarks: PostgreSQL, Redis, the API, workers.

Each test gets its own PostgreSQL database (unique name, dropped afterwards), its own
Redis database number (claimed, flushed before and after), its own data directory with a
small synthetic dataset, the API (`affnas serve`, with its reconciler) and workers
(`affnas worker`) as separate processes, and a team key. The services are found as
:mod:`testkit.services` says (the same environment variables as ``tests/conftest.py``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import redis
from sqlalchemy.engine import make_url

from core.datasets.catalog import register_dataset
from core.db.session import normalize_url
from testkit import services
from testkit.waiting import wait_until

SMALL_DATASET = "synth-e2e"
SMALL_DATASET_IMAGES = 160

# A search small enough to finish in well under a minute on two workers.
SMALL_SEARCH: dict[str, Any] = {
    "dataset": SMALL_DATASET,
    "flops_multipliers": [0.25, 1.0],
    "generations": 2,
    "children": 3,
    "epochs": 1,
    "seed": 7,
    "final_epochs": 2,
}


@dataclass
class Stack:
    env: dict[str, str]
    port: int
    data_dir: Path
    redis_url: str
    database_url: str
    """The database as the test reaches it directly (the stack's processes may go through a proxy)."""
    key: str = ""
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def affnas(self, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "affnas", *args], env=self.env, capture_output=True, text=True,
                              check=check, timeout=120)

    def start(self, name: str, *args: str, env: dict[str, str] | None = None,
              argv: list[str] | None = None) -> subprocess.Popen[bytes]:
        log = open(self.data_dir / f"{name}.log", "ab")  # noqa: SIM115 - closed at teardown
        cmd = argv or [sys.executable, "-m", "affnas", *args]
        proc = subprocess.Popen(cmd, env=env or self.env, stdout=log, stderr=subprocess.STDOUT)
        self.procs[name] = proc
        return proc

    def start_worker(self, name: str, argv: list[str] | None = None) -> subprocess.Popen[bytes]:
        return self.start(name, "worker", "--name", name, argv=argv)

    def wait_workers(self, names: set[str], timeout_s: float = 60.0) -> None:
        """Until every named worker has registered with RQ (it is then listening on the queue)."""
        from rq import Worker

        wait_until(lambda: {w.name for w in Worker.all(connection=self.redis())} >= names,
                   f"workers {sorted(names)} did not register", timeout_s, interval_s=0.2)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        proc = self.procs[name]
        proc.send_signal(sig)
        proc.wait(timeout=30)

    def log(self, name: str) -> str:
        return (self.data_dir / f"{name}.log").read_text(errors="replace")

    @property
    def client(self) -> httpx.Client:
        return httpx.Client(base_url=f"{self.base_url}/api/v1", headers={"Authorization": f"Bearer {self.key}"},
                            timeout=30)

    def redis(self) -> redis.Redis:
        return redis.Redis.from_url(self.redis_url)

    def start_api(self, timeout_s: float = 60.0, processes: int = 1) -> None:
        """`affnas serve` on the stack's port, once it answers its health check."""
        self.start("api", "serve", "--host", "127.0.0.1", "--port", str(self.port), "--processes", str(processes))

        def healthy() -> bool:
            if self.procs["api"].poll() is not None:
                raise AssertionError(f"the API exited with {self.procs['api'].returncode}:\n{self.log('api')[-3000:]}")
            return httpx.get(f"{self.base_url}/api/v1/health", timeout=2).status_code == 200

        wait_until(healthy, lambda: f"the API did not start:\n{self.log('api')[-3000:]}", timeout_s, interval_s=0.2,
                   retry_on=(httpx.HTTPError,))

    def submit(self, **overrides: Any) -> dict[str, Any]:
        with self.client as c:
            response = c.post("/searches", json={**SMALL_SEARCH, **overrides})
        assert response.status_code == 201, response.text
        return dict(response.json())

    def search(self, search_id: int) -> dict[str, Any]:
        with self.client as c:
            response = c.get(f"/searches/{search_id}")
        assert response.status_code == 200, response.text
        return dict(response.json())

    def candidates(self, search_id: int, **params: Any) -> list[dict[str, Any]]:
        items: list[dict[str, Any]] = []
        with self.client as c:
            while True:
                page = c.get(f"/searches/{search_id}/candidates",
                             params={"limit": 500, "offset": len(items), **params}).json()
                items += page["items"]
                if len(items) >= page["total"]:
                    return items

    def wait(self, search_id: int, timeout_s: float = 240.0, until: tuple[str, ...] = ("succeeded", "failed",
                                                                                    "cancelled")) -> dict[str, Any]:
        """Poll until the search ends and every final training has ended too."""
        seen: dict[str, Any] = {}

        def ended() -> dict[str, Any] | None:
            api = self.procs.get("api")
            if api is not None and api.poll() is not None:
                raise AssertionError(f"the API exited with {api.returncode}:\n{self.log('api')[-3000:]}")
            search = seen["search"] = self.search(search_id)
            finals_done = all(
                run["status"] in ("failed", "cancelled")
                or (run["status"] == "succeeded" and not run.get("finals"))  # a simulated search's: none trained
                or ((run.get("final") or {}).get("status") in ("succeeded", "failed", "cancelled")
                and all(f["status"] in ("succeeded", "failed", "cancelled") for f in run.get("finals") or []))
                for run in search["runs"]
            )
            return search if search["status"] in until and (finals_done or search["status"] == "cancelled") else None

        def still() -> str:
            logs = "\n".join(f"--- {n}\n{self.log(n)[-2000:]}" for n in self.procs)
            search = seen.get("search", {})
            return f"search {search_id} still {search.get('status')}:\n{search}\n{logs}"

        return wait_until(ended, still, timeout_s, interval_s=0.5)

    def stop(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


DATABASES = ("postgresql", "sqlite")
"""The stores a stack can run on: a PostgreSQL database of its own, or a SQLite file in its directory."""


@contextmanager
def open_stack(tmp_path: Path, n_images: int = SMALL_DATASET_IMAGES, *, redis_url: str | None = None,
               database_port: int | None = None, env: dict[str, str] | None = None,
               database: str = "postgresql") -> Iterator[Stack]:
    """A migrated database, an empty Redis database, the API and a team; no workers yet.

    ``redis_url``: a Redis of the test's own instead of a claimed database number of the
    shared one; ``database_port``: the processes reach PostgreSQL on this port (a proxy);
    ``env``: settings to override (``AFFNAS_STALE_AFTER_S`` ...); ``database``: one of
    :data:`DATABASES` (SQLite: a file every process of the stack shares, the embedded default's store).
    """
    if database not in DATABASES:
        raise ValueError(f"database: one of {', '.join(DATABASES)} (got {database!r})")
    if database == "sqlite" and database_port is not None:
        raise ValueError("database_port: a proxy stands only in front of PostgreSQL")
    with contextlib.ExitStack() as resources:
        if database == "postgresql":
            db_name, database_url = services.create_database("e2e")
            resources.callback(services.drop_database, db_name)
            database_url = normalize_url(database_url)
        else:
            database_url = f"sqlite:///{tmp_path / 'affnas.db'}"
        if redis_url is None:
            redis_url = services.redis_url(resources.enter_context(services.claimed_redis_db()))
        yield from _serve(tmp_path, n_images, database_url, redis_url, database_port, env or {})


def _serve(tmp_path: Path, n_images: int, database_url: str, redis_url: str, database_port: int | None,
           overrides: dict[str, str]) -> Iterator[Stack]:
    data_dir = tmp_path / "data"
    data_dir.mkdir(parents=True)
    processes_url = database_url
    if database_port is not None:
        processes_url = make_url(database_url).set(port=database_port).render_as_string(hide_password=False)
    env = {
        **os.environ,
        "AFFNAS_DATA_DIR": str(data_dir),
        "AFFNAS_DATABASE_URL": processes_url,
        "AFFNAS_REDIS_URL": redis_url,
        "AFFNAS_HEARTBEAT_S": "1",
        "AFFNAS_STALE_AFTER_S": "10",
        "AFFNAS_RECONCILE_INTERVAL_S": "1",
        # A worker yields the CPU to the API it shares a machine with (niceness 10 by default); here it would
        # yield it to the other test process of a parallel run too, and train ten times slower than the test
        # expects, its heartbeats late enough to be taken for a dead worker's.
        "AFFNAS_WORKER_NICE": "0",
        "PYTHONUNBUFFERED": "1",
        **overrides,
    }
    register_dataset(SMALL_DATASET, "synthetic", None, data_dir / "datasets",
                     options={"n_images": n_images, "seed": 3})
    s = Stack(env=env, port=services.free_port(), data_dir=data_dir, redis_url=redis_url, database_url=database_url)
    try:
        s.affnas("db", "upgrade")
        s.key = s.affnas("team", "create", "e2e").stdout.strip().splitlines()[-1]
        s.start_api()
        yield s
    finally:
        s.stop()
