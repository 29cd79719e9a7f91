"""The API over real HTTP: uvicorn in a thread, and `affnas serve` in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import httpx

from core.artifacts import TFLITE_ARTIFACTS
from search_space.devices import STM32F746G_DISCO
from server.main import create_app
from testkit.factories import add_final, add_generation
from testkit.livehttp import serve_in_thread, wait_for
from testkit.services import free_port
from tests.server.api.helpers import API, search_body

AFFNAS = Path(sys.executable).parent / "affnas"


def test_every_route_over_http(settings, orchestrator, store, auth, tmp_path):
    with serve_in_thread(create_app(settings, orchestrator=orchestrator)) as base, httpx.Client(
        base_url=base + API, headers=auth, timeout=10
    ) as client:
        assert client.get("/health").json() == {"status": "ok", "database": "ok", "queue": "ok"}
        assert client.get("/datasets").json()[0]["name"] == "synthetic"
        created = client.post("/searches", json=search_body())
        assert created.status_code == 201
        search_id = created.json()["id"]
        run_id = created.json()["runs"][0]["id"]
        add_generation(store.session_factory, run_id, 1, 7)
        assert client.get("/searches").json()["total"] == 1
        assert client.get(f"/searches/{search_id}").json()["runs"][0]["best"] is not None
        page = client.get(f"/searches/{search_id}/candidates", params={"sort": "-val_accuracy.mean", "limit": 3})
        assert page.status_code == 200 and page.json()["total"] == 7 and len(page.json()["items"]) == 3
        assert client.get(f"/searches/{search_id}/runs/{run_id}/model.onnx").status_code == 404
        assert client.post("/searches", json=search_body(generations=0)).status_code == 422
        unauthorized = httpx.get(f"{base}{API}/searches", timeout=10)
        assert unauthorized.status_code == 401 and unauthorized.headers["www-authenticate"] == "Bearer"
        assert client.post(f"/searches/{search_id}/cancel").json()["status"] == "cancelled"
        assert client.post(f"/searches/{search_id}/cancel").status_code == 409


def test_the_deliverable_and_its_contradiction_over_http(settings, orchestrator, store, auth):
    sram = STM32F746G_DISCO.sram_bytes
    int8_file, fp32_file = b"the int8 .tflite, as the store keeps it", b"the fp32 .tflite"
    tflite = {"status": "exported", "measured": {"int8": {"arena_bytes": sram + 1, "flash_bytes": len(int8_file)},
                                                 "fp32": {"arena_bytes": 4 * sram, "flash_bytes": len(fp32_file)}},
              "predicted": {"peak_ram_bytes": 1000, "flash_bytes": 1000, "fp32_arena_bytes": 1000,
                            "int8_arena_bytes": 1000}}
    with serve_in_thread(create_app(settings, orchestrator=orchestrator)) as base, httpx.Client(
        base_url=base + API, headers=auth, timeout=10
    ) as client:
        search = client.post("/searches", json=search_body()).json()
        run_id = search["runs"][0]["id"]
        add_generation(store.session_factory, run_id, 1, 7)
        add_final(store.session_factory, run_id, "succeeded",
                  metrics={"test_accuracy": {"mean": 0.8}, "tflite": tflite},
                  artifacts={TFLITE_ARTIFACTS["int8"]: int8_file, TFLITE_ARTIFACTS["fp32"]: fp32_file},
                  predicted={"predicted_arena_bytes": sram, "predicted_tflite_bytes": len(int8_file)})
        deliverable = client.get(f"/searches/{search['id']}").json()["runs"][0]["final"]["deliverable"]
        assert deliverable["precision"] == search["precision"] == "int8" and deliverable["fits_device"] is False
        assert [c["message"] for c in deliverable["contradictions"]] == [
            f"sram: measured {sram + 1:,}-byte int8 arena > {sram:,} bytes, predicted {sram:,}"]
        delivered = httpx.get(base + deliverable["url"], headers=auth, timeout=10)
        assert delivered.status_code == 200 and delivered.content == int8_file


def test_affnas_serve_in_a_subprocess(settings, tmp_path):
    env = {**os.environ, "AFFNAS_DATABASE_URL": settings.resolved_database_url,
           "AFFNAS_REDIS_URL": str(settings.redis_url), "AFFNAS_DATA_DIR": str(settings.data_dir)}
    key = subprocess.run([str(AFFNAS), "team", "create", "http-team"], env=env, capture_output=True, text=True,
                         check=True).stdout.splitlines()[-1]
    port = free_port()
    log = (tmp_path / "serve.log").open("w")
    command = [str(AFFNAS), "serve", "--port", str(port)]
    server = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        base = f"http://127.0.0.1:{port}{API}"
        wait_for(f"{base}/health")
        assert httpx.get(f"{base}/health").json()["status"] == "ok"
        headers = {"Authorization": f"Bearer {key}"}
        assert httpx.get(f"{base}/searches", headers=headers).json()["total"] == 0
        assert httpx.get(f"{base}/datasets", headers=headers).status_code == 200
        assert httpx.get(f"{base}/datasets", headers={"Authorization": "Bearer nope"}).status_code == 401
        assert httpx.get(f"http://127.0.0.1:{port}/openapi.json").status_code == 200
    finally:
        server.terminate()
        server.wait(timeout=20)
        log.close()
