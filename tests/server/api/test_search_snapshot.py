"""A search records its dataset's snapshot at submission and GET /searches/{id} shows it (PostgreSQL and SQLite)."""

from __future__ import annotations

import shutil

from core.datasets import snapshot as snap
from core.datasets.catalog import BUILTIN, DatasetSpec, register_dataset
from core.db.models import Search
from tests.server.api.helpers import API, search_body
from tests.support.archives import tree_archive
from tests.worker.fixtures import write_folder


def _submit(client, auth, **changes) -> dict:
    response = client.post(f"{API}/searches", json=search_body(**changes), headers=auth)
    assert response.status_code == 201, response.text
    return response.json()


def test_a_registered_datasets_snapshot_is_recorded_and_shown(api_client, auth, settings, store, tmp_path):
    root = write_folder(tmp_path / "pairs")
    spec = register_dataset("pairs", "folder", root, settings.datasets_dir)
    expected = snap.dataset_snapshot(spec)
    search = _submit(api_client, auth, dataset="pairs")
    assert search["dataset_snapshot"] == expected
    assert api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["dataset_snapshot"] == expected
    listed = api_client.get(f"{API}/searches", headers=auth).json()["items"]
    assert [s["dataset_snapshot"] for s in listed] == [expected]
    with store.session_factory() as session:
        assert session.get_one(Search, search["id"]).dataset_snapshot == expected

    shutil.copy(root / "masks" / "img1.png", root / "masks" / "img0.png")  # the files change: a new search sees it
    again = _submit(api_client, auth, dataset="pairs")
    assert again["dataset_snapshot"] == snap.dataset_snapshot(spec) != expected


def test_synthetic_records_its_generators_snapshot(api_client, auth):
    assert _submit(api_client, auth)["dataset_snapshot"] == snap.dataset_snapshot(BUILTIN["synthetic"])


def test_files_the_api_cannot_list_record_no_snapshot_and_are_not_refused(api_client, auth, settings, tmp_path):
    (tmp_path / "umd").mkdir()  # no tools/ directory here (the workers may hold the files)
    register_dataset("umd-elsewhere", "umd", tmp_path / "umd", settings.datasets_dir)
    assert _submit(api_client, auth, dataset="umd-elsewhere")["dataset_snapshot"] is None


def test_an_upload_hashes_its_files_once_and_the_search_reuses_it(api_client, auth, settings, tmp_path,
                                                                   monkeypatch):
    monkeypatch.setattr(snap, "_memo", {})
    archive = tree_archive(write_folder(tmp_path / "src"), tmp_path / "pairs.zip")
    hashed = snap.hashes_in_process
    response = api_client.post(f"{API}/datasets", headers=auth, data={"name": "mine", "kind": "folder"},
                               files={"archive": ("dataset.bin", archive.read_bytes(), "application/octet-stream")})
    assert response.status_code == 201, response.text
    assert (settings.cache_dir / "snapshots" / "mine.json").is_file()
    assert snap.hashes_in_process == hashed + 1
    monkeypatch.setattr(snap, "_memo", {})  # another API process on the same machine: the cache file
    search = _submit(api_client, auth, dataset="mine")
    assert snap.hashes_in_process == hashed + 1
    # the same files as the archive's source, wherever they are
    assert search["dataset_snapshot"] == snap.dataset_snapshot(DatasetSpec("copy", "folder", tmp_path / "src"))
