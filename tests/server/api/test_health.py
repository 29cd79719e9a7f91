"""GET /health: 200 when the database and Redis answer, 503 naming what is down."""

from __future__ import annotations

from fastapi.testclient import TestClient

from server.main import create_app
from tests.server.api.helpers import API


def test_ok(api_client):
    response = api_client.get(f"{API}/health")
    assert response.status_code == 200
    assert response.json() == {"status": "ok", "database": "ok", "queue": "ok"}


def test_503_names_the_queue_when_redis_is_down(settings, orchestrator):
    down = settings.model_copy(update={"redis_url": "redis://127.0.0.1:1/0"})
    with TestClient(create_app(down, orchestrator=orchestrator)) as client:
        response = client.get(f"{API}/health")
    assert response.status_code == 503
    body = response.json()
    assert body["status"] == "degraded" and body["database"] == "ok"
    assert body["queue"].startswith("unreachable")


def test_503_names_the_database_when_it_is_down(settings, orchestrator):
    down = settings.model_copy(update={"database_url": "postgresql+psycopg://postgres@127.0.0.1:1/none"})
    with TestClient(create_app(down, orchestrator=orchestrator)) as client:
        response = client.get(f"{API}/health")
    assert response.status_code == 503
    body = response.json()
    assert body["database"].startswith("unreachable") and body["queue"] == "ok"
