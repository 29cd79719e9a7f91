"""A worker that lacks a search's dataset fetches it from the API by its snapshot, checks it, and trains on it.

Real PostgreSQL (and SQLite), Redis and HTTP: the API runs in a thread on its own data
directory, with the dataset in its catalog; each worker has an empty data directory of its
own. The search records the dataset at a path that does not exist on this machine, as a
path on the API's machine does not on a worker's. Jobs run through :func:`worker.tasks.run_job`
with the training step replaced by :class:`StubTrainer`, which records what it was given.
A tampering API is :mod:`tests.support.tarserver`, serving a tar the test built.
"""

from __future__ import annotations

import io
import os
import random
import shutil
import subprocess
import sys
import tarfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi import Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import SecretStr, ValidationError
from sqlalchemy import select

from core.datasets import snapshot as snap
from core.datasets.catalog import DatasetSpec, register_dataset
from core.datasets.snapshot import dataset_files
from core.datasets.transfer import tar_chunks
from core.db.models import Candidate, Search
from core.orchestrator import Orchestrator, create_search
from core.queueing import JobQueue, get_queue
from core.settings import Settings
from search_space.devices import STM32F746G_DISCO
from server.main import create_app
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from testkit.livehttp import serve_in_thread
from testkit.services import free_port
from testkit.waiting import wait_until
from tests.support.doubles import StubTrainer
from tests.support.tarserver import serving_tar
from tests.worker.fixtures import write_folder
from tests.worker.test_tasks_snapshot import run_all
from worker import tasks
from worker.context import WorkerContext
from worker.fetch import DatasetFetchError, dataset_to_train

ROOT = Path(__file__).resolve().parents[2]
FETCH_ERROR = "worker.fetch.DatasetFetchError: "


@pytest.fixture
def api_copy(settings: Settings, tmp_path: Path) -> DatasetSpec:
    """The dataset as the API's machine holds it, in the API's catalog."""
    return register_dataset("pairs", "folder", write_folder(tmp_path / "api-host" / "pairs"), settings.datasets_dir)


@pytest.fixture
def recorded(store: Store, settings: Settings, api_copy: DatasetSpec, tmp_path: Path,
             monkeypatch: pytest.MonkeyPatch) -> tuple[int, str]:
    """A started search on ``pairs`` (two children, one run), recorded at the API copy's snapshot: (id, snapshot)."""
    team, _ = store.create_team(f"fetch-{random.randrange(1 << 30)}")
    request = SearchRequest(dataset="pairs", flops_multipliers=[1.0], generations=1, children=2, epochs=1)
    snapshot = snap.dataset_snapshot(api_copy, settings.cache_dir)
    elsewhere = DatasetSpec("pairs", "folder", tmp_path / "only-on-the-api-host" / "pairs")
    monkeypatch.setattr(snap, "_memo", {})  # the workers are other processes
    search_id = create_search(store.session_factory, new_search(team.id, request, elsewhere, STM32F746G_DISCO,
                                                                request.resolved_space(), dataset_snapshot=snapshot))
    Orchestrator(store.session_factory, JobQueue(get_queue(settings))).start_search(search_id)
    return search_id, snapshot


@pytest.fixture
def fetches(settings: Settings, orchestrator) -> Iterator[tuple[str, list[str]]]:
    """The API over real HTTP, and the path of every request to its worker route."""
    app = create_app(settings, orchestrator=orchestrator)
    seen: list[str] = []

    @app.middleware("http")
    async def count(request: Request, call_next) -> Response:  # type: ignore[no-untyped-def]
        if request.url.path.startswith("/api/v1/worker/"):
            seen.append(request.url.path)
        response: Response = await call_next(request)
        return response

    with serve_in_thread(app) as base:
        yield base, seen


@pytest.fixture
def worker_token(store: Store) -> str:
    return store.create_worker_token("fetch-test")[1]


def worker(store: Store, settings: Settings, tmp_path: Path, api_url: str | None, token: str | None,
           stub: StubTrainer) -> WorkerContext:
    """A worker on this test's stores, with an empty data directory of its own."""
    own = settings.model_copy(update={"heartbeat_s": 0.05, "data_dir": tmp_path / "worker-data",
                                      "api_url": api_url, "worker_token": SecretStr(token) if token else None})
    orchestrator = Orchestrator(store.session_factory, JobQueue(get_queue(settings)))
    return WorkerContext(settings=own, orchestrator=orchestrator, worker_name="fetch-worker", threads=1, trainer=stub)


def errors(store: Store, search_id: int) -> list[str]:
    with store.session_factory() as s:
        return [c.error or "" for c in s.scalars(select(Candidate).where(Candidate.search_id == search_id))]


def test_an_empty_worker_fetches_once_and_trains_on_the_fetched_copy(settings, store, recorded, fetches,
                                                                    worker_token, tmp_path):
    search_id, snapshot = recorded
    base, seen = fetches
    stub = StubTrainer(epochs=1)
    ctx = worker(store, settings, tmp_path, base, worker_token, stub)
    assert run_all(ctx, store, search_id) == [tasks.RECORDED_RESULT] * 3  # two children, then the final
    fetched = ctx.settings.fetched_dir / snapshot
    assert seen == [f"/api/v1/worker/datasets/{snapshot}"]  # one download for three jobs
    assert {t.dataset.path for t in stub.calls} == {fetched}
    assert snap.dataset_snapshot(DatasetSpec("pairs", "folder", fetched)) == snapshot
    assert sorted(p.name for p in ctx.settings.fetched_dir.iterdir()) == [snapshot, f"{snapshot}.lock"]
    with store.session_factory() as s:
        assert s.get_one(Search, search_id).status == "succeeded"


def test_a_tampered_download_fails_the_fingerprint_check_and_trains_nothing(settings, store, recorded, api_copy,
                                                                          worker_token, tmp_path):
    search_id, snapshot = recorded
    assert api_copy.path is not None
    copy = DatasetSpec("pairs", "folder", tmp_path / "tampered")
    shutil.copytree(api_copy.path, tmp_path / "tampered")
    (tmp_path / "tampered" / "masks" / "img1.png").write_bytes((tmp_path / "tampered" / "masks" / "img2.png")
                                                               .read_bytes())
    files = dataset_files(copy)
    stub = StubTrainer(epochs=1)
    with serving_tar(b"".join(tar_chunks(files)), sum(f.size for f in files)) as server:
        ctx = worker(store, settings, tmp_path, server.url, worker_token, stub)
        assert run_all(ctx, store, search_id) == [tasks.RECORDED_ERROR] * 2
    assert stub.calls == []
    got = snap.dataset_snapshot(copy)
    assert errors(store, search_id) == [f"{FETCH_ERROR}the download of dataset pairs does not match snapshot "
                                        f"{snapshot} (got {got}): nothing was trained"] * 2
    assert len(server.requests) == 2 and server.requests[0][1] == f"Bearer {worker_token}"
    assert [p.name for p in ctx.settings.fetched_dir.iterdir()] == [f"{snapshot}.lock"]  # no copy, no partial


def test_a_member_that_escapes_is_refused_and_nothing_is_written_outside(settings, store, recorded, worker_token,
                                                                       tmp_path):
    search_id, _ = recorded
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as archive:
        info = tarfile.TarInfo("images/../../escape.png")
        info.size = 4
        archive.addfile(info, io.BytesIO(b"evil"))
    stub = StubTrainer(epochs=1)
    with serving_tar(buffer.getvalue(), 4) as server:
        ctx = worker(store, settings, tmp_path, server.url, worker_token, stub)
        assert run_all(ctx, store, search_id) == [tasks.RECORDED_ERROR] * 2
    assert stub.calls == []
    assert all("the download was refused (images/../../escape.png: a '..' component would escape" in e
               for e in errors(store, search_id))
    assert not list(tmp_path.rglob("escape.png"))


def test_without_the_settings_the_job_fails_naming_them(settings, store, recorded, tmp_path):
    search_id, _ = recorded
    stub = StubTrainer(epochs=1)
    assert run_all(worker(store, settings, tmp_path, None, None, stub), store, search_id) == [tasks.RECORDED_ERROR] * 2
    assert stub.calls == []
    for error in errors(store, search_id):
        assert error.startswith("core.datasets.layouts.DatasetError: ") and "only-on-the-api-host" in error
        assert "give this worker AFFNAS_API_URL (the API's address) and AFFNAS_WORKER_TOKEN" in error


@pytest.mark.parametrize("credential", ["team key", "revoked", "unreachable"])
def test_a_refused_or_failed_fetch_fails_the_job_with_the_status_and_detail(settings, store, recorded, fetches,
                                                                           worker_token, team_key, tmp_path,
                                                                           credential):
    search_id, snapshot = recorded
    base, seen = fetches
    token = team_key if credential == "team key" else worker_token
    if credential == "revoked":
        store.revoke_worker_tokens(worker_token)
    url = f"http://127.0.0.1:{free_port()}" if credential == "unreachable" else base
    stub = StubTrainer(epochs=1)
    assert run_all(worker(store, settings, tmp_path, url, token, stub), store, search_id) == [tasks.RECORDED_ERROR] * 2
    assert stub.calls == []
    expected = {"team key": "403 a team key is not a worker token", "revoked": "401 invalid or revoked worker token",
                "unreachable": "ConnectError"}[credential]
    assert len(seen) == (0 if credential == "unreachable" else 2)  # each job asked (a refusal is not remembered)
    for error in errors(store, search_id):
        assert error.startswith(f"{FETCH_ERROR}fetching dataset pairs (snapshot {snapshot}) from {url}")
        assert expected in error and error.endswith("nothing was trained")


SCRIPT = """
import logging, sys
from pydantic import SecretStr, ValidationError
from core.datasets.catalog import DatasetSpec
from core.settings import Settings
from worker.fetch import dataset_to_train
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
data_dir, api_url, token, path, snapshot = sys.argv[1:]
settings = Settings(data_dir=data_dir, api_url=api_url, worker_token=SecretStr(token))
print(dataset_to_train(settings, DatasetSpec("pairs", "folder", __import__("pathlib").Path(path)), snapshot).path)
"""


@pytest.mark.parametrize("db_url", ["postgresql"], indirect=True)  # the route's one query: no need of both backends
def test_two_workers_of_one_machine_download_once(settings, orchestrator, store, recorded, worker_token, tmp_path):
    """The first to take the host's lock downloads; its answer is held until the second is seen waiting for it."""
    _, snapshot = recorded
    logs = [tmp_path / f"worker-{i}.log" for i in range(2)]
    app = create_app(settings, orchestrator=orchestrator)
    seen: list[str] = []

    def another_waits() -> bool:
        return any("waiting for another worker" in log.read_text() for log in logs if log.exists())

    @app.middleware("http")
    async def hold(request: Request, call_next) -> Response:  # type: ignore[no-untyped-def]
        if request.url.path.startswith("/api/v1/worker/"):
            seen.append(request.url.path)
            await run_in_threadpool(wait_until, another_waits, "the second worker never waited for the lock", 60)
        response: Response = await call_next(request)
        return response

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with serve_in_thread(app) as base:
        argv = [str(tmp_path / "worker-data"), base, worker_token, str(tmp_path / "not-here"), snapshot]
        workers = [subprocess.Popen([sys.executable, "-c", SCRIPT, *argv], env=env, stdout=subprocess.PIPE,
                                    stderr=log.open("w"), text=True) for log in logs]
        outputs = [w.communicate(timeout=120)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], [log.read_text() for log in logs]
    fetched = str(tmp_path / "worker-data" / "fetched" / snapshot)
    assert [out.strip() for out in outputs] == [fetched, fetched]
    assert len(seen) == 1
    assert sum("was fetched by another worker of this machine" in log.read_text() for log in logs) == 1
    assert sorted(os.listdir(Path(fetched).parent)) == [snapshot, f"{snapshot}.lock"]


@pytest.mark.parametrize(("api_url", "token", "missing"), [
    ("http://127.0.0.1:9", None, "AFFNAS_WORKER_TOKEN"), (None, "affnas_wt_x", "AFFNAS_API_URL")])
def test_half_of_the_settings_fails_naming_the_other(tmp_path, api_url, token, missing):
    own = Settings(data_dir=tmp_path / "worker-data", api_url=api_url, worker_token=token)
    spec = DatasetSpec("pairs", "folder", tmp_path / "not-here")
    with pytest.raises(DatasetFetchError, match=f"but no {missing}: it needs both"):
        dataset_to_train(own, spec, "0" * 64)


def test_an_api_url_that_is_not_http_is_refused_naming_the_setting(tmp_path):
    with pytest.raises(ValidationError, match="AFFNAS_API_URL must be an http:// or https:// address"):
        Settings(data_dir=tmp_path, api_url="api-host:8000", worker_token="affnas_wt_x")
