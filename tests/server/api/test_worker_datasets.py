"""GET /worker/datasets/{snapshot}: workers only, a recorded snapshot's files as a tar (PostgreSQL and SQLite)."""

from __future__ import annotations

import io
import tarfile

import httpx
import pytest

from core.datasets.catalog import DatasetSpec, register_dataset
from core.datasets.snapshot import dataset_files, dataset_snapshot
from core.datasets.transfer import BYTES_HEADER, DATASET_HEADER, FILES_HEADER, URL_PATH
from server.main import create_app
from server.store.workers import TOKEN_PREFIX_CHARS
from testkit.livehttp import serve_in_thread
from tests.server.api.helpers import API, search_body
from tests.worker.fixtures import write_folder


@pytest.fixture
def worker_token(store) -> str:
    return store.create_worker_token("test-worker")[1]


@pytest.fixture
def dataset(settings, tmp_path) -> DatasetSpec:
    return register_dataset("pairs", "folder", write_folder(tmp_path / "api-copy"), settings.datasets_dir)


def _submit(client, auth, dataset: str) -> str:
    response = client.post(f"{API}/searches", json=search_body(dataset=dataset), headers=auth)
    assert response.status_code == 201, response.text
    snapshot: str = response.json()["dataset_snapshot"]
    return snapshot


def _fetch(client, snapshot: str, token: str | None) -> httpx.Response:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    response: httpx.Response = client.get(URL_PATH.format(snapshot=snapshot), headers=headers)
    return response


def test_a_worker_token_gets_a_tar_that_reproduces_the_fingerprint(api_client, auth, dataset, worker_token,
                                                                   tmp_path):
    snapshot = _submit(api_client, auth, "pairs")
    response = _fetch(api_client, snapshot, worker_token)
    assert response.status_code == 200, response.text
    files = dataset_files(dataset)
    assert response.headers["content-type"] == "application/x-tar"
    assert int(response.headers[FILES_HEADER]) == len(files)
    assert int(response.headers[BYTES_HEADER]) == sum(f.size for f in files)
    assert response.headers[DATASET_HEADER] == "pairs"
    assert int(response.headers["content-length"]) == len(response.content)
    with tarfile.open(fileobj=io.BytesIO(response.content)) as archive:
        archive.extractall(tmp_path / "fetched", filter="data")
    assert dataset_snapshot(DatasetSpec("copy", "folder", tmp_path / "fetched")) == snapshot
    assert _fetch(api_client, snapshot, worker_token).content == response.content  # the same bytes every time


def test_no_token_or_a_wrong_one_is_401(api_client, auth, dataset):
    snapshot = _submit(api_client, auth, "pairs")
    missing = _fetch(api_client, snapshot, None)
    assert missing.status_code == 401 and missing.headers["www-authenticate"] == "Bearer"
    assert "missing worker token" in missing.json()["detail"]
    wrong = _fetch(api_client, snapshot, "affnas_wt_not-a-token")
    assert wrong.status_code == 401 and wrong.json() == {"detail": "invalid or revoked worker token"}


def test_a_revoked_token_is_401(api_client, auth, dataset, store, worker_token):
    snapshot = _submit(api_client, auth, "pairs")
    assert _fetch(api_client, snapshot, worker_token).status_code == 200
    (revoked,) = store.revoke_worker_tokens(worker_token[:TOKEN_PREFIX_CHARS])
    assert revoked.revoked_at is not None and store.revoke_worker_tokens(worker_token) == []
    response = _fetch(api_client, snapshot, worker_token)
    assert response.status_code == 401 and response.json() == {"detail": "invalid or revoked worker token"}


def test_a_team_key_is_403_and_a_worker_token_opens_no_team_route(api_client, auth, team_key, dataset,
                                                                   worker_token):
    snapshot = _submit(api_client, auth, "pairs")
    response = _fetch(api_client, snapshot, team_key)
    assert response.status_code == 403
    assert response.json()["detail"].startswith("a team key is not a worker token")
    as_team = api_client.get(f"{API}/searches", headers={"Authorization": f"Bearer {worker_token}"})
    assert as_team.status_code == 401


def test_an_unknown_snapshot_is_404_and_a_malformed_one_422(api_client, auth, dataset, worker_token):
    _submit(api_client, auth, "pairs")
    unknown = _fetch(api_client, "0" * 64, worker_token)
    assert unknown.status_code == 404
    assert unknown.json() == {"detail": f"no search recorded a dataset at snapshot {'0' * 64}"}
    for bad in ("abc", "G" * 64, "A" * 64):
        malformed = _fetch(api_client, bad, worker_token)
        assert malformed.status_code == 422 and malformed.json()["detail"][0]["loc"] == ["path", "snapshot"]


def test_synthetic_has_no_files_404(api_client, auth, worker_token):
    snapshot = _submit(api_client, auth, "synthetic")
    response = _fetch(api_client, snapshot, worker_token)
    assert response.status_code == 404 and "synthetic dataset: it has no files" in response.json()["detail"]


def test_an_api_copy_changed_since_the_search_is_409_naming_both(api_client, auth, dataset, worker_token):
    snapshot = _submit(api_client, auth, "pairs")
    assert dataset.path is not None
    (dataset.path / "masks" / "img3.png").write_bytes(b"tampered on the API's machine")
    now = dataset_snapshot(dataset)
    response = _fetch(api_client, snapshot, worker_token)
    assert response.status_code == 409
    detail = response.json()["detail"]
    assert f"is at snapshot {now}, not {snapshot}" in detail and str(dataset.path) in detail


def test_the_tar_streams_over_real_http(settings, orchestrator, auth, dataset, worker_token):
    with serve_in_thread(create_app(settings, orchestrator=orchestrator)) as base:
        snapshot = httpx.post(f"{base}{API}/searches", json=search_body(dataset="pairs"), headers=auth,
                              timeout=10).json()["dataset_snapshot"]
        with httpx.stream("GET", base + URL_PATH.format(snapshot=snapshot), timeout=10,
                          headers={"Authorization": f"Bearer {worker_token}"}) as response:
            assert response.status_code == 200
            data = b"".join(response.iter_bytes())
    assert len(data) == int(response.headers["content-length"])
    with tarfile.open(fileobj=io.BytesIO(data)) as archive:
        assert [m.name for m in archive.getmembers()] == [f.rel for f in dataset_files(dataset)]
