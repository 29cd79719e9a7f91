"""POST /datasets: a team's archive in a published layout becomes a dataset only that team lists and uses.

Every hostile or broken archive is refused with an error naming the problem and the
member or file, and leaves nothing on disk (no staging directory, no temporary file, no
dataset directory) and no row in the database.
"""

from __future__ import annotations

import io
import os
import uuid
from pathlib import Path

import httpx
import numpy as np
import pytest
import scipy.io
from fastapi.testclient import TestClient
from PIL import Image

from server.main import create_app
from testkit.livehttp import serve_in_thread
from tests.server.api.helpers import API, row_counts, search_body
from tests.support.archives import Entry, hostile_archive, lying_zip, tree_archive
from tests.worker.fixtures import write_folder, write_iit, write_umd

WRITERS = {"umd": write_umd, "iit_aff": write_iit, "folder": write_folder}
SUFFIXES = [".zip", ".tar.gz"]


def upload(client, headers, archive: Path | bytes, name: str = "mine", kind: str = "folder") -> httpx.Response:
    data = archive.read_bytes() if isinstance(archive, Path) else archive
    return client.post(f"{API}/datasets", headers=headers, data={"name": name, "kind": kind},
                       files={"archive": ("dataset.bin", data, "application/octet-stream")})


def on_disk(settings) -> list[str]:
    return sorted(os.listdir(settings.datasets_dir)) if settings.datasets_dir.exists() else []


def other_team(store) -> dict[str, str]:
    _, key = store.create_team(f"other-{uuid.uuid4().hex[:8]}")
    return {"Authorization": f"Bearer {key}"}


def dataset_archive(tmp_path: Path, kind: str, suffix: str, prefix: str = "") -> Path:
    root = WRITERS[kind](tmp_path / f"src-{kind}")
    return tree_archive(root, tmp_path / f"{kind}{suffix}", prefix)


# -- valid archives --------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("kind", ["umd", "iit_aff", "folder"])
def test_an_archive_of_each_layout_becomes_the_teams_dataset(api_client, auth, settings, store, tmp_path, kind,
                                                             suffix):
    response = upload(api_client, auth, dataset_archive(tmp_path, kind, suffix), name=f"mine-{kind}", kind=kind)
    assert response.status_code == 201, response.text
    described = response.json()
    assert (described["name"], described["kind"], described["private"]) == (f"mine-{kind}", kind, True)
    counts = described["counts"]
    assert counts["images"] == {"umd": 12, "iit_aff": 5, "folder": 6}[kind]
    assert counts["train"] > 0 and counts["val"] > 0 and counts["test"] > 0
    assert sum(described["class_balance"].values()) == pytest.approx(1, abs=1e-5)
    assert on_disk(settings) == [f"mine-{kind}"]
    listed = api_client.get(f"{API}/datasets", headers=auth).json()
    assert [d["name"] for d in listed] == [f"mine-{kind}", "synthetic"] and listed[0] == described
    search = api_client.post(f"{API}/searches", json=search_body(dataset=f"mine-{kind}"), headers=auth)
    assert search.status_code == 201, search.text


def test_a_wrapped_archive_is_found_under_its_top_directory(api_client, auth, tmp_path):
    response = upload(api_client, auth, dataset_archive(tmp_path, "umd", ".zip", prefix="part-affordance/"),
                      kind="umd")
    assert response.status_code == 201, response.text
    assert response.json()["path"].endswith("/datasets/mine/part-affordance")


def test_another_team_can_neither_list_nor_use_it(api_client, auth, store, tmp_path):
    assert upload(api_client, auth, dataset_archive(tmp_path, "folder", ".zip")).status_code == 201
    other = other_team(store)
    assert [d["name"] for d in api_client.get(f"{API}/datasets", headers=other).json()] == ["synthetic"]
    before = row_counts(store.session_factory)
    theirs = api_client.post(f"{API}/searches", json=search_body(dataset="mine"), headers=other)
    unknown = api_client.post(f"{API}/searches", json=search_body(dataset="nothing"), headers=other)
    assert theirs.status_code == unknown.status_code == 422
    assert theirs.json() == {"detail": [{**unknown.json()["detail"][0], "input": "mine",
                                         "msg": unknown.json()["detail"][0]["msg"].replace("'nothing'", "'mine'")}]}
    assert row_counts(store.session_factory) == before
    enum = api_client.get("/openapi.json").json()["components"]["schemas"]["SearchRequest"]["properties"]["dataset"]
    assert enum["enum"] == ["synthetic"]


def test_a_taken_name_is_a_409_for_any_team(api_client, auth, store, settings, tmp_path):
    archive = dataset_archive(tmp_path, "folder", ".zip")
    assert upload(api_client, auth, archive).status_code == 201
    for headers in (auth, other_team(store)):
        again = upload(api_client, headers, archive)
        assert again.status_code == 409 and "'mine' already exists" in again.json()["detail"]
    assert upload(api_client, auth, archive, name="synthetic").status_code == 409
    assert on_disk(settings) == ["mine"]


# -- refused archives ------------------------------------------------------------------------
def broken_folder(tmp_path: Path, how: str) -> Path:
    root = write_folder(tmp_path / "src")
    if how == "unpaired mask":
        Image.fromarray(np.zeros((24, 32), np.uint8)).save(root / "masks" / "orphan.png")
    elif how == "missing mask":
        (root / "masks" / "img3.png").unlink()
    elif how == "unknown label":
        Image.fromarray(np.full((24, 32), 5, np.uint8)).save(root / "masks" / "img2.png")
    elif how == "unreadable image":
        (root / "images" / "img4.png").write_bytes(b"\x89PNG but not really")
    return root


BROKEN = [
    ("unpaired mask", "masks/orphan.png: no image pairs with this label file"),
    ("missing mask", "masks/img3.png: missing mask for img3.png"),
    ("unknown label", "masks/img2.png: mask values [5] are outside 0 (background), 1 (grasp), 2 (dont_grasp)"),
    ("unreadable image", "images/img4.png: cannot decode image"),
]


def assert_refused(response: httpx.Response, status: int, message: str) -> None:
    assert response.status_code == status, response.text
    detail = response.json()["detail"]
    text = detail if isinstance(detail, str) else " | ".join(e["msg"] for e in detail)
    assert message in text, text
    if isinstance(detail, list):
        assert all(e["loc"][0] == "body" for e in detail)


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize(("how", "message"), BROKEN, ids=[h for h, _ in BROKEN])
def test_a_broken_dataset_is_refused_naming_the_file_and_nothing_is_kept(api_client, auth, settings, store,
                                                                          tmp_path, suffix, how, message):
    before = row_counts(store.session_factory)
    archive = tree_archive(broken_folder(tmp_path, how), tmp_path / f"a{suffix}")
    response = upload(api_client, auth, archive)
    assert_refused(response, 422, message)
    assert response.json()["detail"][0]["loc"] == ["body", "archive"]
    assert str(settings.data_dir) not in response.text
    assert on_disk(settings) == [] and row_counts(store.session_factory) == before
    assert [d["name"] for d in api_client.get(f"{API}/datasets", headers=auth).json()] == ["synthetic"]


def test_an_unknown_umd_label_names_the_mat_file(api_client, auth, settings, tmp_path):
    root = write_umd(tmp_path / "src")
    scipy.io.savemat(root / "tools" / "knife_02" / "knife_02_00000002_label.mat",
                     {"gt_label": np.full((30, 40), 9, np.uint8)})
    response = upload(api_client, auth, tree_archive(root, tmp_path / "a.tar.gz"), kind="umd")
    assert_refused(response, 422, "tools/knife_02/knife_02_00000002_label.mat: label ids [9] are outside the known")
    assert on_disk(settings) == []


HOSTILE = [
    ([Entry("../escape.png", b"x")], "../escape.png: a '..' component would escape"),
    ([Entry("/tmp/absolute.png", b"x")], "/tmp/absolute.png: an absolute path"),
    ([Entry("images/link.png", kind="symlink", link="/etc/passwd")], "images/link.png: a symbolic link"),
]


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize(("entries", "message"), HOSTILE, ids=[m.split(":")[0] for _, m in HOSTILE])
def test_a_hostile_archive_is_refused_naming_the_member(api_client, auth, settings, store, tmp_path, suffix,
                                                        entries, message):
    before = row_counts(store.session_factory)
    archive = hostile_archive(tmp_path / f"a{suffix}", [Entry("images/img0.png", b"x"), *entries])
    assert_refused(upload(api_client, auth, archive), 422, message)
    assert on_disk(settings) == [] and row_counts(store.session_factory) == before
    assert not (tmp_path / "escape.png").exists() and not Path("/tmp/absolute.png").exists()


def test_a_hard_link_is_refused(api_client, auth, settings, tmp_path):
    archive = hostile_archive(tmp_path / "a.tar.gz", [Entry("images/a.png", b"x"),
                                                      Entry("images/b.png", kind="hardlink", link="/etc/passwd")])
    assert_refused(upload(api_client, auth, archive), 422, "images/b.png: a hard link to '/etc/passwd'")
    assert on_disk(settings) == []


@pytest.fixture
def small_client(settings, orchestrator):
    """A client on a server with small upload limits."""
    small = settings.model_copy(update={"max_upload_bytes": 200_000, "max_unpacked_bytes": 1_000_000,
                                        "max_unpack_ratio": 100_000.0})
    with TestClient(create_app(small, orchestrator=orchestrator)) as client:
        yield client


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_a_bomb_beyond_the_unpacked_limit_is_refused(small_client, auth, settings, store, tmp_path, suffix):
    before = row_counts(store.session_factory)
    archive = hostile_archive(tmp_path / f"a{suffix}", [Entry("images/zeros.png", bytes(5_000_000))])
    assert archive.stat().st_size < 200_000
    assert_refused(upload(small_client, auth, archive), 422,
                   "images/zeros.png: the archive declares more than 1000000 bytes unpacked")
    assert on_disk(settings) == [] and row_counts(store.session_factory) == before


def test_a_bomb_lying_in_its_headers_is_refused(small_client, auth, settings, tmp_path):
    archive = lying_zip(tmp_path / "a.zip", "images/zeros.png", real_bytes=5_000_000, declared_bytes=1000)
    assert_refused(upload(small_client, auth, archive), 422, "images/zeros.png")
    assert on_disk(settings) == []


def test_an_oversize_archive_is_a_413(small_client, auth, settings, tmp_path):
    noise = np.random.default_rng(0).integers(0, 256, 230_000, dtype=np.uint8).tobytes()
    archive = hostile_archive(tmp_path / "a.zip", [Entry("images/noise.png", noise)])
    response = upload(small_client, auth, archive)  # over the archive limit, under the body's
    assert_refused(response, 413, "archive: over 200000 bytes; this server takes archives of at most that")
    assert on_disk(settings) == []
    response = small_client.post(f"{API}/datasets", headers=auth, data={"name": "mine", "kind": "folder"},
                                 files={"archive": ("a.zip", noise * 2, "application/zip")})  # over the body limit
    assert_refused(response, 413, "AFFNAS_MAX_UPLOAD_BYTES")
    assert on_disk(settings) == []


def test_bad_forms_are_422s_naming_the_field(api_client, auth, settings, tmp_path):
    archive = dataset_archive(tmp_path, "folder", ".zip")
    assert_refused(upload(api_client, auth, archive, kind="umd"), 422, "expected a 'tools' directory")
    assert_refused(upload(api_client, auth, archive, kind="synthetic"), 422, "kind: must be one of umd, iit_aff")
    assert_refused(upload(api_client, auth, archive, name="Bad Name"), 422, "must be 1-64 lowercase letters")
    assert_refused(upload(api_client, auth, b"plain text"), 422, "neither a .zip nor a .tar.gz")
    missing = api_client.post(f"{API}/datasets", headers=auth, data={"name": "x"},
                              files={"archive": ("a.zip", b"PK", "application/zip")})
    assert missing.status_code == 422 and {tuple(e["loc"]) for e in missing.json()["detail"]} == {("body", "kind")}
    extra = api_client.post(f"{API}/datasets", headers=auth, data={"name": "x", "kind": "folder", "path": "/etc"},
                            files={"archive": ("a.zip", b"PK", "application/zip")})
    assert extra.status_code == 422 and extra.json()["detail"][0]["loc"] == ["body", "path"]
    not_multipart = api_client.post(f"{API}/datasets", headers=auth, json={"name": "x"})
    assert_refused(not_multipart, 422, "expected a multipart/form-data body")
    assert api_client.post(f"{API}/datasets", data={"name": "x"}).status_code == 401
    assert on_disk(settings) == []


def test_upload_through_a_live_server(settings, orchestrator, auth, tmp_path):
    archive = dataset_archive(tmp_path, "iit_aff", ".tar.gz")
    with serve_in_thread(create_app(settings, orchestrator=orchestrator)) as base, archive.open("rb") as f:
        response = httpx.post(f"{base}{API}/datasets", headers=auth, data={"name": "iit-live", "kind": "iit_aff"},
                              files={"archive": ("iit.tar.gz", f, "application/gzip")}, timeout=30)
        assert response.status_code == 201, response.text
        assert response.json()["counts"]["images"] == 5
        listed = httpx.get(f"{base}{API}/datasets", headers=auth).json()
        assert [d["name"] for d in listed] == ["iit-live", "synthetic"]
        broken = io.BytesIO(b"\x1f\x8b\x08\x00 not really gzip")
        refused = httpx.post(f"{base}{API}/datasets", headers=auth, data={"name": "iit-bad", "kind": "iit_aff"},
                             files={"archive": ("bad.tar.gz", broken, "application/gzip")}, timeout=30)
        assert refused.status_code == 422 and "cannot be read" in refused.text
    assert on_disk(settings) == ["iit-live"]


def test_the_upload_is_documented(api_client):
    doc = api_client.get("/openapi.json").json()
    operation = doc["paths"][f"{API}/datasets"]["post"]
    assert {"201", "401", "409", "413", "422", "503"} <= set(operation["responses"])
    form = operation["requestBody"]["content"]["multipart/form-data"]["schema"]
    assert form["required"] == ["name", "kind", "archive"] and form["properties"]["kind"]["enum"] == [
        "umd", "iit_aff", "folder"]
    schemas = doc["components"]["schemas"]
    for name in ("DatasetOut", "DatasetCounts", "ClassBalance"):
        for field, spec in schemas[name]["properties"].items():
            assert spec.get("description"), f"{name}.{field} has no description"
    assert "Fraction" in schemas["ClassBalance"]["properties"]["grasp"]["description"]
    assert "Object crops" in schemas["DatasetCounts"]["properties"]["train"]["description"]
