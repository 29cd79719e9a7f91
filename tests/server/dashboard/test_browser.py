"""The dashboard and the report in headless Chromium, against a live server holding a finished search.

Every page must be drawn (``body[data-rendered="true"]``) without a script error or a console
error; a screenshot of each goes to the browser tests' output directory (see ``conftest.py``).
"""

from __future__ import annotations

import re
import uuid
from pathlib import Path
from typing import Any

import pytest

from tests.server.dashboard.conftest import Live, Tab, output_dir
from tests.support.finished import finished_search, record_predicted_arena
from tests.support.throwaway_request import THROWAWAY_DEFAULTS, throwaway_document

pytestmark = pytest.mark.browser

FAILED_WITH = "Failed to load resource: the server responded with a status of {}"
TRAINED_POINTS = """() => document.getElementById('scatter').data
    .filter(trace => trace.meta && trace.meta.kind === 'trained')
    .reduce((n, trace) => n + trace.x.length, 0)"""
TRAINED_IDS = """() => document.getElementById('scatter').data
    .filter(trace => trace.meta && trace.meta.kind === 'trained').flatMap(trace => trace.customdata)"""
PLOTS = ("scatter", "best-so-far", "fig3", "fig4", "fig6", "fig7")


def _succeeded_ids(live: Live, search_id: int, key: str | None = None) -> list[int]:
    page = live.get(f"/searches/{search_id}/candidates", key, status="succeeded", limit=500)
    assert page["total"] == len(page["items"])
    return sorted(item["id"] for item in page["items"])


def _signed_in(new_tab: Any, live: Live, key: str | None = None) -> Tab:
    tab: Tab = new_tab()
    tab.sign_in(key or live.finished.team_key)
    return tab


def test_sign_in_page_checks_the_key_and_leads_on(new_tab, live):
    tab: Tab = new_tab()
    tab.page.goto(live.base + "/")
    tab.page.wait_for_url("**/signin?next=%2F")
    tab.wait_rendered()
    tab.screenshot("signin")
    tab.assert_clean()

    tab.page.fill("#api-key", "affnas_not-a-key-of-anyone")
    tab.page.click("#signin button[type=submit]")
    tab.page.wait_for_selector("#signin-error:has-text('not a live API key')")
    assert tab.page.evaluate("window.localStorage.getItem('affnas.apiKey')") is None
    tab.assert_clean(allowed=(FAILED_WITH.format(401),))

    tab.console_errors.clear()
    tab.page.fill("#api-key", live.finished.team_key)
    tab.page.click("#signin button[type=submit]")
    tab.page.wait_for_url(live.base + "/")
    tab.wait_rendered()
    assert tab.page.inner_text("#nav .team") == live.finished.team_name
    tab.assert_clean()


def test_searches_page_lists_the_search(new_tab, live):
    tab = _signed_in(new_tab, live)
    tab.open("/")
    search_id = live.finished.search_id
    link = tab.page.locator(f"#searches a.search-link[href='/searches/{search_id}']")
    assert link.inner_text() == f"#{search_id}"
    row = tab.page.locator(f"#searches tbody tr:has(a[href='/searches/{search_id}'])")
    assert "succeeded" in row.inner_text()
    assert "null" not in tab.page.inner_text("main") and "undefined" not in tab.page.inner_text("main")
    tab.screenshot("searches")
    tab.assert_clean()


def test_search_page_draws_one_point_per_trained_candidate(new_tab, live):
    search_id = live.finished.search_id
    tab = _signed_in(new_tab, live)
    tab.open(f"/searches/{search_id}")
    succeeded = _succeeded_ids(live, search_id)
    assert succeeded
    assert tab.page.evaluate(TRAINED_POINTS) == len(succeeded)
    assert sorted(tab.page.evaluate(TRAINED_IDS)) == succeeded
    for plot in PLOTS:
        assert tab.page.evaluate(f"document.getElementById({plot!r}).data.length") > 0, plot
    search = live.get(f"/searches/{search_id}")
    assert tab.page.locator("#runs tbody tr").count() == len(search["runs"])
    assert tab.page.locator("#table-1 tbody tr").count() == len(search["runs"])
    assert tab.page.inner_text("#strategy").startswith("evolution (1, λ); mutations: step; fidelity: full")
    assert tab.page.inner_text("#deployment") == (f"{search['precision']}; a child is trained only within "
                                                   + ", ".join(search["constraints"]))
    assert tab.page.inner_text("#delivers").startswith("the int8 .tflite of each final model")
    assert "Fits (int8, measured)" in tab.page.inner_text("#table-1 thead")
    assert tab.page.locator("#table-1 tbody td.yes").count() == len(search["runs"])  # every stand-in file fits
    assert tab.page.locator("#contradictions").is_hidden()
    assert f"over {search['budget']['children_trained']} children trained" in tab.page.inner_text("#budget")
    text = tab.page.inner_text("main")
    assert "null" not in text and "undefined" not in text and "NaN" not in text
    assert tab.page.locator("#cancel-search").is_hidden()  # a finished search cannot be cancelled
    tab.screenshot("search")

    with tab.page.expect_download() as download:
        tab.page.click("#download-report")
    assert download.value.suggested_filename == f"affnas-search-{search_id}.html"
    assert "affnas-report" in Path(download.value.path()).read_text(encoding="utf-8")

    point = tab.page.locator("#scatter .scatterlayer .trace .points path").first
    box = point.bounding_box()
    assert box is not None
    tab.page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    tab.page.wait_for_url(re.compile(rf"/searches/{search_id}/candidates/\d+$"))
    assert int(tab.page.url.rsplit("/", 1)[1]) in succeeded
    tab.wait_rendered()
    tab.assert_clean()


def test_candidate_page_draws_the_network_and_its_curve(new_tab, live):
    search_id = live.finished.search_id
    best = live.get(f"/searches/{search_id}")["runs"][0]["best"]
    tab = _signed_in(new_tab, live)
    tab.open(f"/searches/{search_id}/candidates/{best['id']}")
    assert tab.page.inner_text("#canonical") == best["canonical"]
    assert tab.page.locator("#block-diagram li").count() == len(best["genome"]["blocks"]) + 3  # input, head, mask
    assert tab.page.evaluate("document.getElementById('training-curve').data.length") == 3
    assert tab.page.evaluate("document.getElementById('resources').data.length") == 2
    tab.screenshot("candidate")
    tab.assert_clean()


def test_final_model_page_draws_metrics_curve_and_overlay(new_tab, live):
    search_id = live.finished.search_id
    run = live.get(f"/searches/{search_id}")["runs"][0]
    tab = _signed_in(new_tab, live)
    tab.open(f"/searches/{search_id}/runs/{run['id']}")
    assert tab.page.locator("#test-metrics tbody tr").count() == 3
    assert tab.page.locator("#descriptors tbody tr").count() == 5
    figures = tab.page.locator("#device-figures tbody tr")  # the delivered int8 first, then fp32
    assert figures.count() == 2
    measured = run["final"]["measured"]
    assert figures.nth(0).inner_text().startswith("int8 (delivered)")
    assert f"{measured['int8']['arena_bytes'] / 1024:.1f} KiB" in figures.nth(0).inner_text()
    assert f"{measured['fp32']['arena_bytes'] / 1024:.1f} KiB" in figures.nth(1).inner_text()
    assert tab.page.locator("#contradictions").count() == 0  # the stand-in figures agree with the prediction
    delivered = tab.page.locator("button.download").first
    assert (delivered.get_attribute("data-kind"), delivered.inner_text()) == ("tflite_int8", "TFLite int8 (delivered)")
    assert tab.page.evaluate("document.getElementById('final-curve').data.length") == 3
    tab.page.wait_for_function("() => { const img = document.getElementById('overlay');"
                               " return img.complete && img.naturalWidth > 0; }")
    text = tab.page.inner_text("main")
    assert "null" not in text and "undefined" not in text and "NaN" not in text
    tab.screenshot("final")
    with tab.page.expect_download() as download:
        tab.page.click("button.download[data-kind=metrics]")
    assert download.value.suggested_filename == f"run-{run['id']}-metrics.json"
    assert "test_accuracy" in Path(download.value.path()).read_text(encoding="utf-8")
    tab.assert_clean()


def _fill_form(tab: Tab, **values: str) -> None:
    for name, value in values.items():
        tab.page.fill(f"#field-{name}", value)


def test_the_form_submits_a_search(new_tab, live):
    before = live.get("/searches")["total"]
    tab = _signed_in(new_tab, live)
    tab.open("/")
    _fill_form(tab, flops_multipliers="0.5, 1", generations="2", children="3", epochs="1", seed="11")
    tab.page.click("#submit-search")
    tab.page.wait_for_url(re.compile(r"/searches/\d+$"))
    tab.wait_rendered()
    search_id = int(tab.page.url.rsplit("/", 1)[1])
    search = live.get(f"/searches/{search_id}")
    assert (search["status"], search["flops_multipliers"], search["generations"], search["children"],
            search["epochs"], search["seed"]) == ("queued", [0.5, 1.0], 2, 3, 1, 11)
    assert live.orchestrator.started == [search_id]
    assert tab.page.evaluate(TRAINED_POINTS) == 0
    tab.screenshot("search-queued")

    tab.open("/")
    assert tab.page.locator(f"#searches a[href='/searches/{search_id}']").count() == 1
    assert live.get("/searches")["total"] == before + 1
    tab.assert_clean()


def test_a_bad_field_shows_the_apis_message_beside_it_and_creates_nothing(new_tab, live):
    body = {"dataset": "synthetic", "flops_multipliers": [9], "generations": 2, "children": 3, "epochs": 1, "seed": 0}
    with live.api() as client:
        answer = client.post("/searches", json=body)
    assert answer.status_code == 422
    message = answer.json()["detail"][0]["msg"]
    before = live.get("/searches")["total"]

    tab = _signed_in(new_tab, live)
    tab.open("/")
    _fill_form(tab, flops_multipliers="9", generations="2", children="3", epochs="1")
    tab.page.click("#submit-search")
    error = tab.page.locator("#error-flops_multipliers")
    error.wait_for()
    tab.page.wait_for_function("() => document.getElementById('error-flops_multipliers').textContent !== ''")
    assert message in error.inner_text()
    for other in ("generations", "children", "epochs", "form"):
        assert tab.page.inner_text(f"#error-{other}") == ""
    assert tab.page.url == live.base + "/"
    assert tab.page.is_enabled("#submit-search")
    assert live.get("/searches")["total"] == before
    assert live.orchestrator.started == []
    tab.screenshot("searches-422")
    tab.assert_clean(allowed=(FAILED_WITH.format(422),))


def test_the_form_offers_every_field_and_submits_the_options_chosen(new_tab, live):
    with live.api() as client:
        request = client.get(live.base + "/openapi.json").json()["components"]["schemas"]["SearchRequest"]
    tab = _signed_in(new_tab, live)
    tab.open("/")
    for name in request["properties"]:  # every field of POST /searches has its row
        assert tab.page.locator(f"#row-{name}").count() == 1, name
    for name, prop in request["properties"].items():  # the API's defaults, filled in
        if prop.get("type") == "integer" and "default" in prop:
            assert tab.page.input_value(f"#field-{name}") == str(prop["default"]), name
    assert tab.page.is_hidden("#row-population") and tab.page.is_hidden("#row-eta")  # parameters of others
    tab.page.select_option("#field-strategy", label="aging")
    tab.page.wait_for_selector("#row-population", state="visible")
    assert tab.page.is_hidden("#row-eta")
    tab.page.select_option("#field-fidelity", label="halving")
    tab.page.wait_for_selector("#row-eta", state="visible")
    _fill_form(tab, flops_multipliers="0.5", generations="2", children="4", epochs="4", population="8",
               sample_size="2", eta="2", batch_size="32", lr="0.01", final_epochs="7",
               search_space='{"input_size": {"low": 40, "high": 48}}')
    tab.page.select_option("#field-penalty", label="val_loss")
    tab.page.select_option("#field-mutation", label="resample")
    tab.page.check("#field-inherit")
    tab.page.check("#field-measure_on_board")
    tab.page.select_option("#field-precision", label="fp32")
    for name in ("sram", "flash"):  # of the default, all three, latency alone is left: the paper's search
        tab.page.uncheck(f"#field-constraints input[value={name}]")
    tab.screenshot("searches-form-options")
    tab.page.click("#submit-search")
    tab.page.wait_for_url(re.compile(r"/searches/\d+$"))
    tab.wait_rendered()
    search = live.get(f"/searches/{int(tab.page.url.rsplit('/', 1)[1])}")
    chosen = ("strategy", "population", "sample_size", "fidelity", "eta", "mutation", "inherit", "measure_on_board",
              "batch_size", "lr", "penalty", "flops_multipliers", "children", "epochs", "precision", "constraints")
    assert {name: search[name] for name in chosen} == {
        "strategy": "aging", "population": 8, "sample_size": 2, "fidelity": "halving", "eta": 2,
        "mutation": "resample", "inherit": True, "measure_on_board": True, "batch_size": 32, "lr": 0.01,
        "penalty": "val_loss", "flops_multipliers": [0.5], "children": 4, "epochs": 4, "precision": "fp32",
        "constraints": ["latency"]}
    assert search["recipe"]["final_epochs"] == 7
    assert (search["search_space"]["input_size"]["low"], search["search_space"]["input_size"]["high"]) == (40, 48)
    tab.assert_clean()


def test_a_field_added_to_the_request_model_is_drawn_and_sent_by_the_form(new_tab, live, monkeypatch):
    """The page of an app whose document has four throwaway fields (tests.support.throwaway_request): the form
    draws each by its kind, with its default, and sends it; the API, which has no such field, refuses each,
    and its message shows beside it."""
    monkeypatch.setattr(live.app, "openapi", throwaway_document)
    before = live.get("/searches")["total"]
    tab = _signed_in(new_tab, live)
    tab.open("/")
    page = tab.page
    assert page.eval_on_selector("#field-throwaway_choice", "s => [...s.options].map(o => o.text)") == [
        "plain", "spicy"]
    assert page.eval_on_selector("#field-throwaway_choice", "s => s.selectedOptions[0].text") == "plain"
    assert [page.is_checked(f"#field-throwaway_choices-{i}") for i in range(3)] == [True, True, False]
    assert not page.is_checked("#field-throwaway_flag")
    assert page.input_value("#field-throwaway_count") == "3"
    assert page.get_attribute("#field-throwaway_count", "placeholder") == "1–9"
    assert "A throwaway bounded integer" in page.inner_text("#row-throwaway_count")

    page.select_option("#field-throwaway_choice", label="spicy")
    page.uncheck("#field-throwaway_choices-0")
    page.check("#field-throwaway_choices-2")
    page.check("#field-throwaway_flag")
    _fill_form(tab, throwaway_count="7", flops_multipliers="1", generations="1", children="1", epochs="1")
    with page.expect_request(lambda r: r.method == "POST" and r.url.endswith("/api/v1/searches")) as sent:
        page.click("#submit-search")
    body = sent.value.post_data_json
    assert {name: body[name] for name in THROWAWAY_DEFAULTS} == {
        "throwaway_choice": "spicy", "throwaway_choices": ["sound", "touch"], "throwaway_flag": True,
        "throwaway_count": 7}
    for name in THROWAWAY_DEFAULTS:
        page.wait_for_function(f"() => document.getElementById('error-{name}').textContent !== ''")
        assert "Extra inputs are not permitted" in page.inner_text(f"#error-{name}")
    assert page.inner_text("#error-form") == ""
    assert live.get("/searches")["total"] == before
    tab.screenshot("searches-form-throwaway")
    tab.assert_clean(allowed=(FAILED_WITH.format(422),))


def test_cancel_withdraws_a_queued_search(new_tab, live):
    body = {"dataset": "synthetic", "flops_multipliers": [1.0], "generations": 2, "children": 2, "epochs": 1}
    with live.api() as client:
        answer = client.post("/searches", json=body)
    assert answer.status_code == 201, answer.text
    search_id = answer.json()["id"]
    tab = _signed_in(new_tab, live)
    tab.open(f"/searches/{search_id}")
    assert tab.page.inner_text("h1 .badge") == "queued"
    assert tab.page.is_hidden("#cancel-confirm")
    tab.page.click("#cancel-search")
    tab.page.wait_for_selector("#cancel-confirm", state="visible")
    tab.page.click("#cancel-yes")
    tab.page.wait_for_selector("h1 .badge:text-is('cancelled')")
    assert live.get(f"/searches/{search_id}")["status"] == "cancelled"
    assert live.orchestrator.cancelled == [search_id]
    assert tab.page.is_hidden("#cancel-search") and tab.page.is_hidden("#cancel-confirm")
    tab.screenshot("search-cancelled")
    tab.page.reload()
    tab.wait_rendered()
    assert tab.page.inner_text("h1 .badge") == "cancelled"
    tab.assert_clean()


def test_another_team_sees_none_of_the_first_teams_searches(new_tab, live):
    other_name = f"another-team-{uuid.uuid4().hex[:8]}"
    _, other_key = live.store.create_team(other_name)
    search_id = live.finished.search_id
    run_id = live.get(f"/searches/{search_id}")["runs"][0]["id"]
    candidate_id = _succeeded_ids(live, search_id)[0]
    tab = _signed_in(new_tab, live, other_key)
    tab.open("/")
    assert tab.page.inner_text("#nav .team") == other_name
    assert tab.page.is_visible("#no-searches")
    assert tab.page.locator("#searches").count() == 0
    tab.screenshot("searches-other-team")
    tab.assert_clean()

    for path in (f"/searches/{search_id}", f"/searches/{search_id}/candidates/{candidate_id}",
                 f"/searches/{search_id}/runs/{run_id}"):
        tab.open(path, expect="error")
        assert "not found" in tab.page.inner_text("main .error"), path
    tab.screenshot("search-other-team")
    tab.assert_clean(allowed=(FAILED_WITH.format(404),))


def test_sign_out_forgets_the_key(new_tab, live):
    tab = _signed_in(new_tab, live)
    tab.open("/")
    tab.page.click("#signout")
    tab.page.wait_for_url(live.base + "/signin")
    tab.wait_rendered()
    assert tab.page.evaluate("window.localStorage.getItem('affnas.apiKey')") is None
    assert tab.page.locator("#signout").count() == 0
    tab.page.goto(live.base + f"/searches/{live.finished.search_id}")
    tab.page.wait_for_url("**/signin?next=*")
    tab.assert_clean()


def test_the_report_draws_its_plots_without_a_network(new_tab, live, tmp_path: Path):
    search_id = live.finished.search_id
    with live.api() as client:
        answer = client.get(f"/searches/{search_id}/report.html")
    assert answer.status_code == 200, answer.text
    html = answer.text
    urls = set(re.findall(r"https?://[^\s\"'<>()\\]*", html))
    assert {url for url in urls if not url.startswith(live.base + "/") and url != live.base} == set()

    report = tmp_path / f"report-{search_id}.html"
    report.write_text(html, encoding="utf-8")
    tab: Tab = new_tab()
    blocked: list[str] = []

    def only_local(route: Any) -> None:
        url = route.request.url
        if url.startswith(("file:", "data:", "about:", "blob:")):
            route.continue_()
        else:
            blocked.append(url)
            route.abort()

    tab.page.route("**/*", only_local)
    tab.page.goto(report.as_uri())
    tab.wait_rendered()
    for plot in PLOTS:
        assert tab.page.evaluate(f"document.getElementById({plot!r}).data.length") > 0, plot
    assert tab.page.evaluate(TRAINED_POINTS) == len(_succeeded_ids(live, search_id))
    links = tab.page.eval_on_selector_all("a[href]", "links => links.map(a => a.href)")
    assert links and all(link.startswith(live.base + "/") for link in links), links
    assert blocked == []
    tab.screenshot("report")
    tab.assert_clean()
    assert (output_dir() / "report.png").is_file()


def test_a_measurement_that_contradicts_the_prediction_is_shown_on_every_page(new_tab, live, tmp_path: Path):
    finished = finished_search(live.store, tmp_path / "artifacts")  # a team of its own: the shared search stays
    sram = live.get(f"/searches/{live.finished.search_id}")["device_profile"]["sram_bytes"]
    run_ids = record_predicted_arena(live.store, finished.search_id, sram + 1)  # predicted over, measured within
    search = live.get(f"/searches/{finished.search_id}", finished.team_key)
    messages = [c["message"] for run in search["runs"] for c in run["final"]["deliverable"]["contradictions"]]
    assert len(messages) == len(run_ids) == 2 and all(m.startswith("sram: measured ") for m in messages)
    tab = _signed_in(new_tab, live, finished.team_key)

    tab.open(f"/searches/{finished.search_id}/runs/{run_ids[0]}")
    assert messages[0] in tab.page.inner_text("#contradictions")
    tab.screenshot("final-contradicted")

    tab.open(f"/searches/{finished.search_id}")
    items = tab.page.locator("#contradictions li")
    assert [items.nth(i).inner_text() for i in range(items.count())] == [
        f"×{run['multiplier']:g}: {message}" for run, message in zip(search["runs"], messages, strict=True)]
    assert tab.page.locator("#table-1 tbody td.yes").count() == 2  # it fits, as measured, whatever was predicted

    with live.api(finished.team_key) as client:
        html = client.get(f"/searches/{finished.search_id}/report.html").text
    report = tmp_path / "report-contradicted.html"
    report.write_text(html, encoding="utf-8")
    tab.page.goto(report.as_uri())
    tab.wait_rendered()
    assert tab.page.locator("#contradictions li").count() == 2
    assert messages[1] in tab.page.inner_text("#contradictions")
    tab.assert_clean()


# -- a pareto search: its front on the scatter, its hypervolume, Table I by member ------------------------------
PARETO = {"objective": "pareto", "final_front": 2, "population": 4, "constraints": ["latency"]}
TRACES_OF = """kind => document.getElementById('scatter').data.filter(t => t.meta && t.meta.kind === kind)"""
SVG_TRACE = """([plot, kind]) => {
    const group = [...document.querySelectorAll(`#${plot} .scatterlayer .trace`)].find((node) => node.__data__
      && node.__data__[0] && node.__data__[0].trace.meta && node.__data__[0].trace.meta.kind === kind);
    return group ? {points: group.querySelectorAll('.points path').length,
                    lines: group.querySelectorAll('path.js-line').length} : null;
  }"""


@pytest.fixture(scope="module")
def pareto(live: Live, tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A finished pareto search of a team of its own (the shared threshold search stays as it is)."""
    return finished_search(live.store, tmp_path_factory.mktemp("pareto") / "artifacts", **PARETO)


def _svg_trace(tab: Tab, plot: str, kind: str) -> dict[str, int]:
    """The points and lines plotly drew as SVG for the trace of ``kind`` (its group holds the trace as its datum)."""
    drawn = tab.page.evaluate(SVG_TRACE, [plot, kind])
    assert drawn is not None, kind
    return drawn


def _legend(tab: Tab, plot: str) -> list[str]:
    return tab.page.eval_on_selector_all(f"#{plot} .legend .legendtext", "nodes => nodes.map(n => n.textContent)")


def test_a_pareto_search_page_draws_its_front_its_hypervolume_and_a_row_per_member(new_tab, live, pareto):
    search = live.get(f"/searches/{pareto.search_id}", pareto.team_key)
    front = live.get(f"/searches/{pareto.search_id}/front", pareto.team_key)
    members = front["members"]
    with_final = [m for m in members if m["final"]]
    [run] = search["runs"]
    assert len(members) >= 2 and len(with_final) == len(run["finals"]) == 2
    tab = _signed_in(new_tab, live, pareto.team_key)
    tab.open(f"/searches/{pareto.search_id}")

    # the scatter: the members as diamonds joined along latency, a ring on each with a final model, in the legend
    [drawn] = tab.page.evaluate(TRACES_OF, "front")
    assert drawn["customdata"] == [m["id"] for m in members]  # fastest first, as the API lists them
    assert drawn["x"] == [m["predicted_latency_s"] for m in members]
    assert drawn["y"] == [m["val_accuracy"]["mean"] for m in members]
    assert (drawn["mode"], drawn["line"]["shape"], drawn["marker"]["symbol"]) == ("lines+markers", "hv", "diamond")
    assert [t["customdata"] for t in tab.page.evaluate(TRACES_OF, "front_final")] == [[m["id"] for m in with_final]]
    assert tab.page.evaluate(TRACES_OF, "pareto") == []  # the front is the API's, not the two axes' own
    assert _svg_trace(tab, "scatter", "front") == {"points": len(members), "lines": 1}
    assert _svg_trace(tab, "scatter", "front_final") == {"points": len(with_final), "lines": 0}
    legend = _legend(tab, "scatter")
    assert f"front ({len(members)} non-dominated in error, latency and arena)" in legend
    assert "front member with a final model" in legend
    assert tab.page.evaluate(TRAINED_POINTS) == len(_succeeded_ids(live, pareto.search_id, pareto.team_key))

    # the hypervolume: a point per generation, its axes labelled, the reference point under it as the API gives it
    volumes = front["hypervolume"]
    assert [v["generation"] for v in volumes] == [1, 2, 3]
    assert tab.page.is_visible("#hypervolume-section")
    [line] = tab.page.evaluate("document.getElementById('hypervolume').data")
    assert (line["x"], line["y"]) == ([v["generation"] for v in volumes], [v["hypervolume"] for v in volumes])
    assert _svg_trace(tab, "hypervolume", "hypervolume") == {"points": len(volumes), "lines": 1}
    assert tab.page.text_content("#hypervolume .xtitle") == "generation"
    assert (tab.page.text_content("#hypervolume .ytitle") or "").startswith("hypervolume")
    reference, ideal = front["reference_point"], front["ideal_point"]
    latency = float(f"{reference['predicted_latency_s']:.4g}")
    caption = tab.page.inner_text("#hypervolume-reference")
    assert (f"Reference point (the worst corner): validation error {reference['validation_error']:g}, predicted "
            f"latency {latency:g} s, predicted arena "
            f"{reference['predicted_arena_bytes']:,} bytes; ideal point: validation error "
            f"{ideal['validation_error']:g}") in caption
    assert reference["predicted_arena_bytes"] == search["device_profile"]["sram_bytes"]

    # Table I: a row per member, fastest first, with its rank and, where it has one, its final model
    rows = tab.page.locator("#table-1 tbody tr")
    assert rows.count() == len(members)
    assert tab.page.eval_on_selector_all("#table-1 tbody tr", "rows => rows.map(r => Number(r.dataset.candidate))") == [
        m["id"] for m in members]
    for i, member in enumerate(members):
        cells = rows.nth(i).locator("td")
        assert cells.nth(0).inner_text() == str(member["rank_position"])
        assert member["canonical"] in cells.nth(1).inner_text()
        links = rows.nth(i).locator("a.final-link")
        if member["final"]:
            assert links.get_attribute("href") == f"/searches/{pareto.search_id}/finals/{member['final']['id']}"
            assert links.inner_text() == member["final"]["status"]
        else:
            assert links.count() == 0 and "no final training" in rows.nth(i).inner_text()
    assert tab.page.locator("#table-1 tbody td.yes").count() == len(with_final)  # every stand-in file fits
    assert "The front, a member per row" in tab.page.inner_text("#table-1-section h2")
    assert tab.page.locator("#runs .finals-count").inner_text() == "best-ranked of 2 final models: 2 succeeded"
    text = tab.page.inner_text("main")
    assert "null" not in text and "undefined" not in text and "NaN" not in text
    assert tab.page.evaluate("document.getElementById('fig3').data[0].x.length") == len(with_final)
    assert tab.page.evaluate("document.getElementById('fig6').data[0].x.length") == len(members)
    tab.screenshot("search-pareto")

    final = with_final[0]["final"]
    with tab.page.expect_download() as download:
        tab.page.click(f"#table-1 button.download[data-final='{final['id']}']")
    assert download.value.suggested_filename == f"final-{final['id']}-model_int8.tflite"
    tab.page.click(f"#table-1 a.final-link[href$='/finals/{final['id']}']")
    tab.page.wait_for_url(re.compile(rf"/searches/{pareto.search_id}/finals/{final['id']}$"))
    tab.wait_rendered()
    assert tab.page.inner_text("h1").startswith(f"Final model #{final['id']} of front member #{final['candidate']}")
    assert with_final[0]["canonical"] in tab.page.inner_text("main")
    assert tab.page.locator("#device-figures tbody tr").count() == 2
    with tab.page.expect_download() as download:
        tab.page.click("button.download[data-kind=metrics]")
    assert download.value.suggested_filename == f"final-{final['id']}-metrics.json"
    tab.screenshot("final-pareto")
    tab.assert_clean()


def test_a_threshold_search_page_draws_no_front_and_asks_for_none(new_tab, live):
    search_id = live.finished.search_id
    tab = _signed_in(new_tab, live)
    asked: list[str] = []
    tab.page.on("request", lambda request: asked.append(request.url))
    tab.open(f"/searches/{search_id}")
    assert tab.page.evaluate(TRACES_OF, "front") == [] and tab.page.evaluate(TRACES_OF, "front_final") == []
    assert len(tab.page.evaluate(TRACES_OF, "pareto")) == 1  # the candidates no other beats on the two axes
    assert not any(text.startswith("front") for text in _legend(tab, "scatter"))
    assert tab.page.is_hidden("#hypervolume-section")
    assert tab.page.locator("#table-1 tbody tr").count() == len(live.get(f"/searches/{search_id}")["runs"])
    assert "Best network per threshold" in tab.page.inner_text("#table-1-section h2")
    assert tab.page.locator("#runs .finals-count").count() == 0
    assert [url for url in asked if url.endswith("/front")] == []
    tab.assert_clean()


def test_the_report_of_a_pareto_search_draws_its_front_without_a_network(new_tab, live, pareto, tmp_path: Path):
    with live.api(pareto.team_key) as client:
        html = client.get(f"/searches/{pareto.search_id}/report.html").text
    front = live.get(f"/searches/{pareto.search_id}/front", pareto.team_key)
    report = tmp_path / "report-pareto.html"
    report.write_text(html, encoding="utf-8")
    tab: Tab = new_tab()
    blocked: list[str] = []

    def only_local(route: Any) -> None:
        if route.request.url.startswith(("file:", "data:", "about:", "blob:")):
            route.continue_()
        else:
            blocked.append(route.request.url)
            route.abort()

    tab.page.route("**/*", only_local)
    tab.page.goto(report.as_uri())
    tab.wait_rendered()
    [drawn] = tab.page.evaluate(TRACES_OF, "front")
    assert drawn["customdata"] == [m["id"] for m in front["members"]]
    assert tab.page.evaluate("document.getElementById('hypervolume').data[0].x") == [
        v["generation"] for v in front["hypervolume"]]
    assert "Reference point (the worst corner)" in tab.page.inner_text("#hypervolume-reference")
    assert tab.page.locator("#table-1 tbody tr").count() == len(front["members"])
    links = tab.page.eval_on_selector_all("#table-1 a.final-link", "links => links.map(a => a.href)")
    assert links == [f"{live.base}/searches/{pareto.search_id}/finals/{m['final']['id']}"
                     for m in front["members"] if m["final"]]
    assert tab.page.locator("#table-1 button.download").count() == 0  # the report holds no key to fetch files with
    assert blocked == []
    tab.screenshot("report-pareto")
    tab.assert_clean()


def test_the_form_offers_a_pareto_searchs_parameters_and_submits_them(new_tab, live):
    tab = _signed_in(new_tab, live)
    tab.open("/")
    page = tab.page
    assert page.eval_on_selector("#field-objective", "s => [...s.options].map(o => o.text)") == ["threshold", "pareto"]
    assert page.is_visible("#row-strategy") and page.is_hidden("#row-final_front")
    page.select_option("#field-strategy", label="aging")  # then the objective the strategy is not offered under
    page.wait_for_selector("#row-sample_size", state="visible")
    page.select_option("#field-objective", label="pareto")
    page.wait_for_selector("#row-final_front", state="visible")
    assert page.is_hidden("#row-strategy")  # pareto's own, nsga2
    assert page.is_visible("#row-population")  # nsga2's population
    assert page.is_hidden("#row-sample_size")  # aging's, which is not chosen once the strategy is not offered
    assert "1–20" in page.inner_text("#row-final_front")
    _fill_form(tab, flops_multipliers="0.5, 1", generations="2", children="3", epochs="1", population="6",
               final_front="3")
    with page.expect_request(lambda r: r.method == "POST" and r.url.endswith("/api/v1/searches")) as sent:
        page.click("#submit-search")
    body = sent.value.post_data_json
    assert body is not None and "strategy" not in body and "sample_size" not in body
    page.wait_for_url(re.compile(r"/searches/\d+$"))
    tab.wait_rendered()
    search = live.get(f"/searches/{int(page.url.rsplit('/', 1)[1])}")
    assert {name: search[name] for name in ("objective", "strategy", "population", "final_front", "flops_multipliers")
            } == {"objective": "pareto", "strategy": "nsga2", "population": 6, "final_front": 3,
                  "flops_multipliers": [0.5, 1.0]}
    assert len(search["runs"]) == 1 and search["runs"][0]["multiplier"] == 1.0
    assert page.is_visible("#hypervolume-section")  # a queued pareto search: its front has no member yet
    assert "appears once a child has been trained in full" in page.inner_text("#hypervolume-section")
    assert page.locator("#table-1 tbody tr").inner_text() == "no candidate trained in full yet"
    tab.screenshot("search-pareto-queued")
    tab.assert_clean()
