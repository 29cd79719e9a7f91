"""The final model's files: 404 with a clear message until the final training succeeded, then served."""

from __future__ import annotations

import hashlib

import pytest

from testkit.factories import add_final, add_generation
from tests.server.api.helpers import API, search_body

FILES = {"onnx": ("model.onnx", b"onnx-bytes"), "overlay": ("overlay.png", b"\x89PNG"),
         "metrics": ("metrics.json", b'{"f_beta_w": 0.7}'), "weights": ("weights.pt", b"torch")}


@pytest.fixture
def run(api_client, auth, store):
    search = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()
    run_id = search["runs"][0]["id"]
    add_generation(store.session_factory, run_id, 1, 7)
    return search["id"], run_id


def test_404_before_a_final_model_exists(api_client, auth, run):
    search_id, run_id = run
    response = api_client.get(f"{API}/searches/{search_id}/runs/{run_id}/model.onnx", headers=auth)
    assert response.status_code == 404
    assert response.json() == {"detail": f"run {run_id} has no final model yet"}
    response = api_client.get(f"{API}/searches/{search_id}/runs/9999/model.onnx", headers=auth)
    assert response.json() == {"detail": f"run 9999 of search {search_id} not found"}


def test_404_while_the_final_model_trains(api_client, auth, store, run):
    search_id, run_id = run
    add_final(store.session_factory, run_id, "running")
    response = api_client.get(f"{API}/searches/{search_id}/runs/{run_id}/overlay.png", headers=auth)
    assert response.status_code == 404
    assert response.json() == {"detail": f"the final model of run {run_id} is not ready (status: running)"}


def test_files_are_served_from_the_store_once_succeeded(api_client, auth, store, run):
    search_id, run_id = run
    add_final(store.session_factory, run_id, "succeeded", artifacts={kind: content for kind, (_, content)
                                                                     in FILES.items()})
    view = api_client.get(f"{API}/searches/{search_id}", headers=auth).json()
    final = view["runs"][0]["final"]
    assert final["status"] == "succeeded" and final["metrics"]["f_beta_w"] == 0.7
    base = f"{API}/searches/{search_id}/runs/{run_id}"
    # no TFLite export recorded (a worker without affnas[tflite]): those links are null
    assert final["artifacts"] == {**{kind: f"{base}/{name}" for kind, (name, _) in FILES.items()},
                                  "tflite": None, "tflite_int8": None}
    assert final["measured"] is None and final["fits_device"] is None
    for kind, url in final["artifacts"].items():
        if url is None:
            continue
        response = api_client.get(url, headers=auth)
        assert response.status_code == 200
        assert response.content == FILES[kind][1]
        assert response.headers["content-disposition"] == f'attachment; filename="{FILES[kind][0]}"'
        assert response.headers["etag"] == f'"{hashlib.sha256(FILES[kind][1]).hexdigest()}"'
    assert api_client.get(f"{base}/overlay.png", headers=auth).headers["content-type"] == "image/png"


def test_another_teams_files_are_404(api_client, store, run):
    search_id, run_id = run
    add_final(store.session_factory, run_id, "succeeded", artifacts={"onnx": b"onnx-bytes"})
    _, other_key = store.create_team("another-lab")
    response = api_client.get(f"{API}/searches/{search_id}/runs/{run_id}/model.onnx",
                              headers={"Authorization": f"Bearer {other_key}"})
    assert response.status_code == 404
    assert response.json() == {"detail": f"run {run_id} of search {search_id} not found"}


def test_files_of_a_model_recorded_before_the_store_kept_them_are_served_from_disk(
        api_client, auth, store, run, tmp_path):
    search_id, run_id = run
    paths = {}
    for kind, (name, content) in FILES.items():
        path = tmp_path / name
        path.write_bytes(content)
        paths[kind] = str(path)
    add_final(store.session_factory, run_id, "succeeded", paths)
    base = f"{API}/searches/{search_id}/runs/{run_id}"
    for kind, (name, content) in FILES.items():
        response = api_client.get(f"{base}/{name}", headers=auth)
        assert response.status_code == 200
        assert response.content == content, kind


def test_a_missing_file_is_404(api_client, auth, store, run, tmp_path):
    search_id, run_id = run
    add_final(store.session_factory, run_id, "succeeded", {"onnx": str(tmp_path / "gone.onnx")})
    response = api_client.get(f"{API}/searches/{search_id}/runs/{run_id}/model.onnx", headers=auth)
    assert response.status_code == 404
    assert response.json() == {"detail": f"the onnx file of run {run_id} is missing"}
    response = api_client.get(f"{API}/searches/{search_id}/runs/{run_id}/weights.pt", headers=auth)
    assert response.status_code == 404
