"""Bearer-key auth on every route but /health: no key, a wrong key or a revoked key is a 401."""

from __future__ import annotations

import pytest

from tests.server.api.helpers import API, search_body

PROTECTED: list[tuple[str, str]] = [
    ("POST", "/searches"),
    ("GET", "/searches"),
    ("GET", "/searches/1"),
    ("POST", "/searches/1/cancel"),
    ("GET", "/searches/1/candidates"),
    ("GET", "/searches/1/runs/1/model.onnx"),
    ("GET", "/searches/1/runs/1/overlay.png"),
    ("GET", "/searches/1/runs/1/metrics.json"),
    ("GET", "/searches/1/runs/1/weights.pt"),
    ("GET", "/datasets"),
]


def _call(client, method, path, headers):
    kwargs = {"json": search_body()} if method == "POST" and path == "/searches" else {}
    return client.request(method, API + path, headers=headers, **kwargs)


@pytest.mark.parametrize(("method", "path"), PROTECTED)
def test_missing_key_is_401(api_client, method, path):
    response = _call(api_client, method, path, {})
    assert response.status_code == 401
    assert response.headers["www-authenticate"] == "Bearer"
    assert "API key" in response.json()["detail"]


@pytest.mark.parametrize(
    "header", ["Bearer affnas_not-a-key", "Basic dXNlcjpwYXNz", "Bearer", "affnas_no_scheme"]
)
def test_wrong_key_is_401(api_client, auth, header):
    for method, path in PROTECTED:
        response = _call(api_client, method, path, {"Authorization": header})
        assert response.status_code == 401, (method, path)
        assert response.headers["www-authenticate"] == "Bearer"
        assert isinstance(response.json()["detail"], str)


def test_revoked_key_is_401(api_client, store, team_key, auth):
    assert api_client.get(f"{API}/searches", headers=auth).status_code == 200
    revoked = store.revoke_keys(team_key[:15])
    assert len(revoked) == 1
    response = api_client.get(f"{API}/searches", headers=auth)
    assert response.status_code == 401
    assert response.json() == {"detail": "invalid or revoked API key"}


def test_health_needs_no_key(api_client):
    assert api_client.get(f"{API}/health").status_code == 200


def test_only_the_hash_of_a_key_is_stored(store, team_key):
    from sqlalchemy import select

    from core.db.models import ApiKey
    from server.store.teams import hash_key

    with store.session_factory() as session:
        rows = session.execute(select(ApiKey.key_hash, ApiKey.key_prefix)).all()
    assert rows == [(hash_key(team_key), team_key[:15])]
    assert team_key.startswith("affnas_") and len(team_key) > 40
