"""The self-contained HTML report (``GET /searches/{id}/report.html``, :mod:`server.report`)."""

from __future__ import annotations

import json
import re

from search_space.devices import STM32F746G_DISCO
from search_space.precisions import INT8
from server.dashboard.assets import PLOTLY_JS, read_asset
from server.report import REPORT_SCRIPTS, inline_script
from tests.server.api.helpers import API
from tests.support.finished import finished_search, record_predicted_arena

DATA = re.compile(r'<script type="application/json" id="affnas-report">(.*?)</script>', re.DOTALL)


def test_inline_scripts_cannot_end_their_element_or_spell_an_address():
    source = 'let a = "</script><!-- x"; let b = "</SCRIPT >"; let c = "http://example.org/x";'
    safe = inline_script(source)
    assert "</script" not in safe.lower() and "<!--" not in safe and "://" not in safe
    # the same string literals to JavaScript: each escape only adds a backslash before / or !
    assert safe.replace("\\/", "/").replace("\\!", "!") == source


def test_the_report_embeds_its_data_scripts_and_styles(api_client, store, tmp_path):
    finished = finished_search(store, tmp_path / "artifacts")
    headers = {"Authorization": f"Bearer {finished.team_key}"}
    response = api_client.get(f"{API}/searches/{finished.search_id}/report.html", headers=headers)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    assert f'filename="affnas-search-{finished.search_id}.html"' in response.headers["content-disposition"]
    html = response.text
    assert '<script src=' not in html and '<link rel="stylesheet"' not in html  # nothing loaded from elsewhere
    assert html.count("<script>") == len(REPORT_SCRIPTS)
    match = DATA.search(html)
    assert match is not None
    data = json.loads(match.group(1))
    search = api_client.get(f"{API}/searches/{finished.search_id}", headers=headers).json()
    columns = api_client.get(f"{API}/searches/{finished.search_id}/columns", headers=headers).json()
    assert data["search"] == search and data["columns"] == columns
    assert data["server_url"] == "http://testserver"
    assert len(columns["id"]) == search["progress"]["children_done"] + sum(
        1 for status in columns["status"] if status == "rejected")


def test_the_report_holds_each_deliverable_and_where_its_figures_contradict_the_prediction(api_client, store, tmp_path):
    finished = finished_search(store, tmp_path / "artifacts")
    sram = STM32F746G_DISCO.sram_bytes
    record_predicted_arena(store, finished.search_id, sram + 1)  # the stand-in arenas measured well within it
    html = api_client.get(f"{API}/searches/{finished.search_id}/report.html",
                          headers={"Authorization": f"Bearer {finished.team_key}"}).text
    match = DATA.search(html)
    assert match is not None
    runs = json.loads(match.group(1))["search"]["runs"]
    for run in runs:
        deliverable, measured = run["final"]["deliverable"], run["final"]["measured"][INT8]
        assert (deliverable["precision"], deliverable["fits_device"]) == (INT8, True)
        assert [c["message"] for c in deliverable["contradictions"]] == [
            f"sram: measured {measured['arena_bytes']:,}-byte int8 arena <= {sram:,} bytes, predicted {sram + 1:,}"]
    assert "final.deliverable.contradictions" in html  # drawn by the search view (the browser test sees it)


def test_a_pareto_searchs_report_embeds_its_front_and_a_threshold_searchs_none(api_client, store, tmp_path):
    pareto = finished_search(store, tmp_path / "pareto", objective="pareto", final_front=2, population=4,
                             constraints=["latency"])
    threshold = finished_search(store, tmp_path / "threshold")
    embedded = {}
    for finished in (pareto, threshold):
        headers = {"Authorization": f"Bearer {finished.team_key}"}
        match = DATA.search(api_client.get(f"{API}/searches/{finished.search_id}/report.html", headers=headers).text)
        assert match is not None
        embedded[finished.search_id] = json.loads(match.group(1))["front"]
    front = api_client.get(f"{API}/searches/{pareto.search_id}/front",
                           headers={"Authorization": f"Bearer {pareto.team_key}"}).json()
    assert front["members"] and embedded[pareto.search_id] == front  # the API's answer, drawn by front.js
    assert embedded[threshold.search_id] is None


def test_the_reports_only_addresses_are_the_servers(api_client, store, tmp_path):
    finished = finished_search(store, tmp_path / "artifacts")
    html = api_client.get(f"{API}/searches/{finished.search_id}/report.html",
                          headers={"Authorization": f"Bearer {finished.team_key}"}).text
    spelled = set(re.findall(r"https?://[^\s\"'<>)]*", html))
    assert spelled and all(url.startswith("http://testserver") for url in spelled), spelled
    # The URIs written escaped (``:\/\/``) are plotly.js's own strings (licence headers, map-tile services
    # for map traces): none is in the project's scripts, styles, markup or data. That the report never
    # requests one is the browser test's part (tests/server/dashboard).
    plotly = inline_script(read_asset(PLOTLY_JS))
    escaped = set(re.findall(r"https?:\\/\\/[^\s\"'<>)]*", html))
    assert escaped and all(url in plotly for url in escaped)
    outside_plotly = html.replace(plotly, "")
    assert not re.findall(r"https?:\\/\\/", outside_plotly)


def test_another_teams_report_is_a_404(api_client, store, tmp_path, auth):
    finished = finished_search(store, tmp_path / "artifacts")
    response = api_client.get(f"{API}/searches/{finished.search_id}/report.html", headers=auth)
    assert response.status_code == 404
    assert response.json() == {"detail": f"search {finished.search_id} not found"}
