"""The dashboard's routes: page shells, their headers, and the static assets they name."""

from __future__ import annotations

import json
import re

import pytest

from search_space.precisions import PRECISIONS
from server.dashboard.assets import PLOTLY_JS, STATIC_DIR, plotly_js_path
from server.dashboard.pages import PAGES

PAGE_PATHS = {
    "searches": "/", "signin": "/signin", "search": "/searches/3", "candidate": "/searches/3/candidates/7",
    "final": "/searches/3/runs/2",
}
SCRIPT_SRC = re.compile(r'<script src="([^"]+)"></script>')


@pytest.mark.parametrize("page", sorted(PAGES))
def test_every_page_is_a_shell_with_its_scripts_and_security_headers(api_client, page):
    response = api_client.get(PAGE_PATHS[page])  # no key: a shell holds no team data
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    policy = response.headers["content-security-policy"]
    assert "script-src 'self'" in policy and "connect-src 'self'" in policy and "frame-ancestors 'none'" in policy
    assert response.headers["x-content-type-options"] == "nosniff"
    body = response.text
    assert f'data-page="{page}"' in body
    scripts = SCRIPT_SRC.findall(body)
    assert scripts[:2] == ["/static/common.js", "/static/api.js"]
    assert scripts[2:] == [f"/static/{name}" for name in PAGES[page].scripts]
    for src in scripts:  # every script a page names is served
        asset = api_client.get(src)
        assert asset.status_code == 200, src
        assert asset.headers["content-type"].startswith("text/javascript"), src
    assert "http://" not in body and "https://" not in body  # nothing from elsewhere


def test_page_ids_reach_the_scripts_as_data_attributes(api_client):
    body = api_client.get("/searches/3/candidates/7").text
    assert 'data-search-id="3"' in body and 'data-candidate-id="7"' in body


def test_a_final_model_by_its_own_id_is_the_final_page(api_client):
    response = api_client.get("/searches/3/finals/5")  # a pareto run's front member's final model
    assert response.status_code == 200
    body = response.text
    assert 'data-page="final"' in body and 'data-search-id="3"' in body and 'data-final-id="5"' in body
    assert SCRIPT_SRC.findall(body)[2:] == [f"/static/{name}" for name in PAGES["final"].scripts]
    assert api_client.get("/searches/3/finals/0").status_code == 422


@pytest.mark.parametrize("path", ["/searches/0", "/searches/abc", "/searches/99999999999", "/searches/1/runs/-1"])
def test_a_page_path_with_a_bad_id_is_a_json_422(api_client, path):
    response = api_client.get(path)
    assert response.status_code == 422
    assert response.headers["content-type"] == "application/json"


def test_the_plotly_bundle_is_the_installed_packages_file(api_client):
    response = api_client.get(f"/static/{PLOTLY_JS}")
    assert response.status_code == 200
    assert response.content == plotly_js_path().read_bytes()
    assert b"plotly.js" in response.content[:400]


@pytest.mark.parametrize("name", ["nothing.js", "..%2Fpages.py", "pages.py", "__init__.py", "%2Fetc%2Fpasswd"])
def test_only_asset_files_are_served(api_client, name):
    response = api_client.get(f"/static/{name}")
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/json"


def test_every_static_file_is_served_with_its_media_type(api_client):
    types = {".js": "text/javascript", ".css": "text/css", ".svg": "image/svg+xml"}
    files = [p for p in STATIC_DIR.iterdir() if p.suffix in types]
    assert {p.name for p in files} >= {"common.js", "api.js", "style.css", "favicon.svg"}
    for path in files:
        response = api_client.get(f"/static/{path.name}")
        assert response.status_code == 200, path.name
        assert response.headers["content-type"].startswith(types[path.suffix]), path.name
        assert response.content == path.read_bytes()


def test_no_page_is_in_the_openapi_document(api_client):
    paths = api_client.get("/openapi.json").json()["paths"]
    assert all(path.startswith("/api/v1/") for path in paths), sorted(paths)


def test_the_static_scripts_spell_no_url_and_no_inline_handler():
    for path in STATIC_DIR.iterdir():
        text = path.read_text(encoding="utf-8")
        if path.suffix == ".svg":
            continue  # an SVG names its XML namespace
        assert "http://" not in text and "https://" not in text, path.name
        assert not re.search(r"\bon[a-z]+\s*=\s*[\"']", text), path.name  # the CSP forbids inline handlers


def test_the_final_pages_vocabulary_lists_the_precisions_the_default_first(api_client):
    body = api_client.get(PAGE_PATHS["final"]).text
    match = re.search(r'<script type="application/json" id="affnas-vocabulary">(.*?)</script>', body)
    assert match is not None
    precisions = json.loads(match.group(1))["precisions"]
    assert precisions == list(PRECISIONS.names()) and precisions[0] == PRECISIONS.default
