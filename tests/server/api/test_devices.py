"""GET/POST /devices and POST /devices/calibrate, and searches on a team's profile, on PostgreSQL and SQLite."""

from __future__ import annotations

import json
import math
import random
import uuid

import numpy as np
import pytest
from fastapi.testclient import TestClient

from core import planner
from core.orchestrator import in_transaction
from search_space.devices import (
    BASE_FLOPS,
    STM32F746G_DISCO,
    DeviceProfile,
    default_base_flops,
    fit_profile,
    flops_threshold,
)
from tests.server.api.helpers import API, row_counts, search_body
from tests.support.planning import drive, hashed_result

SLOPE, INTERCEPT = 0.108, 0.1
"""The board of these tests: twice the STM32F746G-DISCO's seconds per MFlop, a smaller fixed cost."""
ON_THE_LINE = [(f, f / 1e6 * SLOPE + INTERCEPT) for f in (500_000, 2_000_000, 7_500_000, 13_400_000, 40_000_000)]


def _measurements(pairs):
    return [{"flops": f, "latency_s": t} for f, t in pairs]


def _calibration(name="myboard", pairs=ON_THE_LINE, **changes):
    body = {"name": name, "sram_bytes": 256 * 1024, "flash_bytes": 2 * 1024 * 1024,
            "measurements": _measurements(pairs)}
    body.update(changes)
    return body


def _explicit(name="given", **changes):
    body = {"name": name, "seconds_per_mflop": 0.02, "intercept_s": 0.05, "sram_bytes": 512 * 1024,
            "flash_bytes": 2 * 1024 * 1024}
    body.update(changes)
    return body


def _post(client, auth, path, body, expect=201):
    response = client.post(f"{API}{path}", json=body, headers=auth)
    assert response.status_code == expect, response.text[:2000]
    return response.json()


@pytest.fixture
def other_auth(store):
    """Request headers of a second team."""
    _, key = store.create_team(f"other-{uuid.uuid4().hex[:8]}")
    return {"Authorization": f"Bearer {key}"}


# -- calibration ---------------------------------------------------------------------------
def test_calibrating_on_points_of_a_line_recovers_it(api_client, auth):
    device = _post(api_client, auth, "/devices/calibrate", _calibration())
    assert (device["name"], device["builtin"]) == ("myboard", False)
    assert device["seconds_per_mflop"] == pytest.approx(SLOPE, rel=1e-12)
    assert device["intercept_s"] == pytest.approx(INTERCEPT, rel=1e-12)
    assert (device["sram_bytes"], device["flash_bytes"]) == (256 * 1024, 2 * 1024 * 1024)
    calibration = device["calibration"]
    assert calibration["n_points"] == len(ON_THE_LINE)
    assert calibration["r_squared"] == pytest.approx(1.0, abs=1e-12)
    assert calibration["max_abs_error_s"] == pytest.approx(0.0, abs=1e-12)
    assert calibration["measurements"] == _measurements(ON_THE_LINE)
    assert api_client.get(f"{API}/devices/myboard", headers=auth).json() == device


def test_calibrating_on_noisy_points_reports_the_fit_as_least_squares_does(api_client, auth):
    rng = random.Random(4)
    pairs = [(f, f / 1e6 * 0.054 + 0.2648 + rng.gauss(0, 0.02))
             for f in (rng.randrange(200_000, 60_000_000) for _ in range(40))]
    device = _post(api_client, auth, "/devices/calibrate", _calibration("noisy", pairs))
    xs = np.array([f / 1e6 for f, _ in pairs])
    ys = np.array([t for _, t in pairs])
    slope, intercept = np.polyfit(xs, ys, 1)
    residuals = ys - (slope * xs + intercept)
    r_squared = 1 - float(residuals @ residuals) / float(((ys - ys.mean()) ** 2).sum())
    assert device["seconds_per_mflop"] == pytest.approx(slope, rel=1e-9)
    assert device["intercept_s"] == pytest.approx(intercept, rel=1e-9)
    calibration = device["calibration"]
    assert calibration["r_squared"] == pytest.approx(r_squared, rel=1e-9)
    assert 0.9 < calibration["r_squared"] < 1
    assert calibration["max_abs_error_s"] == pytest.approx(float(np.abs(residuals).max()), rel=1e-9)
    assert calibration["max_abs_error_s"] > 0.01


@pytest.mark.parametrize(("pairs", "message"), [
    ([(1_000_000, 0.5), (2_000_000, 0.4), (3_000_000, 0.3)], "does not grow with flops"),
    ([(1_000_000, 0.5), (2_000_000, 0.5)], "does not grow with flops"),
    ([(5_000_000, 0.5), (5_000_000, 0.6), (5_000_000, 0.7)], "the same flops"),
    ([(1, 1e-9), (2**62, 1e-9 + 1e-12)], "outside"),
], ids=["falling", "flat", "one-flops", "too-fast"])
def test_a_fit_that_gives_no_threshold_is_422_naming_measurements(api_client, auth, store, pairs, message):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/devices/calibrate", json=_calibration(pairs=pairs), headers=auth)
    assert response.status_code == 422, response.text
    [error] = response.json()["detail"]
    assert error["loc"] == ["body", "measurements"] and message in error["msg"]
    assert row_counts(store.session_factory) == before


BAD_CALIBRATIONS: list[tuple[dict, tuple]] = [
    ({"measurements": _measurements(ON_THE_LINE[:1])}, ("body", "measurements")),
    ({"measurements": []}, ("body", "measurements")),
    ({"measurements": "1,2"}, ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": 0, "latency_s": 0.3}]},
     ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": 2_000_000, "latency_s": -0.3}]},
     ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": 2.5e6, "latency_s": 0.3}]},
     ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": "2000000", "latency_s": 0.3}]},
     ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": 2_000_000, "latency_s": "0.3"}]},
     ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": 2_000_000, "latency_s": 0.3, "x": 1}]},
     ("body", "measurements")),
    ({"measurements": [{"flops": 1_000_000, "latency_s": 0.2}, {"flops": 2**63, "latency_s": 0.3}]},
     ("body", "measurements")),
    ({"sram_bytes": True}, ("body", "sram_bytes")),
    ({"sram_bytes": 0}, ("body", "sram_bytes")),
    ({"flash_bytes": 2**63}, ("body", "flash_bytes")),
    ({"flash_bytes": 1.5}, ("body", "flash_bytes")),
    ({"name": ""}, ("body", "name")),
    ({"name": "My Board"}, ("body", "name")),
    ({"name": "x" * 65}, ("body", "name")),
    ({"name": 7}, ("body", "name")),
    ({"seconds_per_mflop": 0.05}, ("body", "seconds_per_mflop")),
]


@pytest.mark.parametrize(("changes", "loc"), BAD_CALIBRATIONS, ids=[str(c)[:60] for c, _ in BAD_CALIBRATIONS])
def test_a_bad_calibration_is_422_naming_the_field_and_writes_nothing(api_client, auth, store, changes, loc):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/devices/calibrate", json=_calibration(**changes), headers=auth)
    assert response.status_code == 422, response.text
    assert any(tuple(e["loc"][:2]) == loc for e in response.json()["detail"]), response.json()
    assert row_counts(store.session_factory) == before


@pytest.mark.parametrize("text", [
    '{"name": "b", "sram_bytes": 1, "flash_bytes": 1, "measurements": [{"flops": 1, "latency_s": NaN}, '
    '{"flops": 2, "latency_s": 1}]}',
    '{"name": "b", "sram_bytes": 1, "flash_bytes": 1, "measurements": [{"flops": 1, "latency_s": Infinity}, '
    '{"flops": 2, "latency_s": 1}]}',
    '{"name": "b", "sram_bytes": 1, "flash_bytes": 1, "measurements": [{"flops": 1, "latency_s": 1e400}, '
    '{"flops": 2, "latency_s": 1}]}',
])
def test_a_non_finite_latency_is_422_with_a_body_that_encodes(api_client, auth, store, text):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/devices/calibrate", content=text.encode(),
                               headers={**auth, "content-type": "application/json"})
    assert response.status_code == 422, response.text
    assert response.json()["detail"][0]["loc"][:2] == ["body", "measurements"]
    assert "NaN" not in response.text and "Infinity" not in response.text
    assert row_counts(store.session_factory) == before


def test_more_measurements_than_the_bound_is_422_even_under_a_larger_body_limit(settings, orchestrator, store, auth):
    from server.main import create_app

    roomy = settings.model_copy(update={"max_request_bytes": 4 * 1024 * 1024})
    pairs = [(1_000_000 + i, 0.3 + i * 1e-9) for i in range(10_001)]
    with TestClient(create_app(roomy, orchestrator=orchestrator)) as client:
        before = row_counts(store.session_factory)
        response = client.post(f"{API}/devices/calibrate", json=_calibration(pairs=pairs), headers=auth)
        assert response.status_code == 422
        assert response.json()["detail"][0]["loc"] == ["body", "measurements"]
        assert row_counts(store.session_factory) == before
        _post(client, auth, "/devices/calibrate", _calibration(pairs=pairs[:10_000]))


def test_a_calibration_over_the_body_limit_is_413(api_client, auth, store):
    before = row_counts(store.session_factory)
    pairs = [(1_000_000 + i, 0.3 + i * 1e-9) for i in range(5_000)]
    response = api_client.post(f"{API}/devices/calibrate", json=_calibration(pairs=pairs), headers=auth)
    assert response.status_code == 413 and "AFFNAS_MAX_REQUEST_BYTES" in response.json()["detail"]
    assert row_counts(store.session_factory) == before


# -- listing, creating, reading --------------------------------------------------------------
def test_the_builtin_is_listed_for_every_team(api_client, auth):
    [builtin] = api_client.get(f"{API}/devices", headers=auth).json()
    assert builtin == {"name": "stm32f746g-disco", "seconds_per_mflop": 0.054, "intercept_s": 0.2648,
                       "sram_bytes": 320 * 1024, "flash_bytes": 1024 * 1024, "builtin": True, "calibration": None}
    assert api_client.get(f"{API}/devices/stm32f746g-disco", headers=auth).json() == builtin


def test_a_given_profile_is_created_listed_and_read(api_client, auth, store):
    before = row_counts(store.session_factory)
    device = _post(api_client, auth, "/devices", _explicit())
    assert device == {**_explicit(), "builtin": False, "calibration": None}
    assert row_counts(store.session_factory)["device_profiles"] == before["device_profiles"] + 1
    _post(api_client, auth, "/devices/calibrate", _calibration("a-board.v1_x"))
    names = [d["name"] for d in api_client.get(f"{API}/devices", headers=auth).json()]
    assert names == ["stm32f746g-disco", "a-board.v1_x", "given"]
    assert api_client.get(f"{API}/devices/given", headers=auth).json() == device


def test_an_unknown_profile_is_404_and_a_bad_name_422(api_client, auth):
    response = api_client.get(f"{API}/devices/esp32", headers=auth)
    assert response.status_code == 404 and response.json() == {"detail": "device profile 'esp32' not found"}
    assert api_client.get(f"{API}/devices/Esp32", headers=auth).status_code == 422


def test_devices_need_a_key(api_client):
    assert api_client.get(f"{API}/devices").status_code == 401
    assert api_client.post(f"{API}/devices", json=_explicit()).status_code == 401
    assert api_client.post(f"{API}/devices/calibrate", json=_calibration()).status_code == 401


BAD_PROFILES: list[tuple[dict, tuple]] = [
    ({"seconds_per_mflop": 0}, ("body", "seconds_per_mflop")),
    ({"seconds_per_mflop": -0.05}, ("body", "seconds_per_mflop")),
    ({"seconds_per_mflop": 1e-12}, ("body", "seconds_per_mflop")),
    ({"seconds_per_mflop": "0.05"}, ("body", "seconds_per_mflop")),
    ({"seconds_per_mflop": True}, ("body", "seconds_per_mflop")),
    ({"intercept_s": -0.1}, ("body", "intercept_s")),
    ({"intercept_s": 1e9}, ("body", "intercept_s")),
    ({"intercept_s": None}, ("body", "intercept_s")),
    ({"sram_bytes": 0}, ("body", "sram_bytes")),
    ({"sram_bytes": 2**63}, ("body", "sram_bytes")),
    ({"sram_bytes": "1"}, ("body", "sram_bytes")),
    ({"flash_bytes": -1}, ("body", "flash_bytes")),
    ({"name": "-lead"}, ("body", "name")),
    ({"name": "a/b"}, ("body", "name")),
    ({"measurements": []}, ("body", "measurements")),
]


@pytest.mark.parametrize(("changes", "loc"), BAD_PROFILES, ids=[str(c)[:60] for c, _ in BAD_PROFILES])
def test_a_bad_profile_is_422_naming_the_field_and_writes_nothing(api_client, auth, store, changes, loc):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/devices", json=_explicit(**changes), headers=auth)
    assert response.status_code == 422, response.text
    assert any(tuple(e["loc"][:2]) == loc for e in response.json()["detail"]), response.json()
    assert row_counts(store.session_factory) == before


@pytest.mark.parametrize("text", ['{"name": "b", "seconds_per_mflop": NaN, "intercept_s": 0, "sram_bytes": 1, '
                                  '"flash_bytes": 1}',
                                  '{"name": "b", "seconds_per_mflop": 0.1, "intercept_s": Infinity, "sram_bytes": 1, '
                                  '"flash_bytes": 1}'])
def test_a_non_finite_model_is_422(api_client, auth, store, text):
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/devices", content=text.encode(),
                               headers={**auth, "content-type": "application/json"})
    assert response.status_code == 422
    json.loads(response.text)
    assert row_counts(store.session_factory) == before


def test_a_name_taken_is_409_and_writes_nothing(api_client, auth, store):
    first = _post(api_client, auth, "/devices/calibrate", _calibration())
    before = row_counts(store.session_factory)
    again = api_client.post(f"{API}/devices/calibrate", json=_calibration(pairs=[(1_000_000, 0.2), (2_000_000, 0.3)]),
                            headers=auth)
    assert again.status_code == 409
    assert again.json() == {"detail": "the team already has a device profile named 'myboard'; profiles never change, "
                                      "so give a new one another name (e.g. a version suffix)"}
    assert api_client.post(f"{API}/devices", json=_explicit("myboard"), headers=auth).status_code == 409
    builtin = api_client.post(f"{API}/devices", json=_explicit("stm32f746g-disco"), headers=auth)
    assert builtin.status_code == 409 and "built-in" in builtin.json()["detail"]
    assert api_client.post(f"{API}/devices/calibrate", json=_calibration("stm32f746g-disco"),
                           headers=auth).status_code == 409
    assert row_counts(store.session_factory) == before
    assert api_client.get(f"{API}/devices/myboard", headers=auth).json() == first
    recalibrated = _calibration("myboard-v2", pairs=[(1_000_000, 0.2), (2_000_000, 0.3)])
    assert _post(api_client, auth, "/devices/calibrate", recalibrated)["seconds_per_mflop"] == pytest.approx(0.1)


# -- teams ---------------------------------------------------------------------------------------
def test_a_teams_profiles_are_its_own(api_client, auth, other_auth, store):
    mine = _post(api_client, auth, "/devices/calibrate", _calibration())
    assert [d["name"] for d in api_client.get(f"{API}/devices", headers=other_auth).json()] == ["stm32f746g-disco"]
    assert api_client.get(f"{API}/devices/myboard", headers=other_auth).status_code == 404
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/searches", json=search_body(device="myboard"), headers=other_auth)
    assert response.status_code == 422
    [error] = response.json()["detail"]
    assert error["loc"] == ["body", "device"] and "unknown device 'myboard'" in error["msg"]
    assert row_counts(store.session_factory) == before
    theirs = _post(api_client, other_auth, "/devices", _explicit("myboard"))  # the same name, another team
    assert api_client.get(f"{API}/devices/myboard", headers=auth).json() == mine
    assert api_client.get(f"{API}/devices/myboard", headers=other_auth).json() == theirs
    search = _post(api_client, auth, "/searches", search_body(device="myboard"))
    assert search["device_profile"]["seconds_per_mflop"] == pytest.approx(SLOPE)


# -- searches on a team's profile --------------------------------------------------------------
def _fitted() -> DeviceProfile:
    return fit_profile("myboard", ON_THE_LINE, sram_bytes=256 * 1024, flash_bytes=2 * 1024 * 1024).profile


def test_a_search_on_a_calibrated_profile_takes_its_thresholds_from_it(api_client, auth):
    _post(api_client, auth, "/devices/calibrate", _calibration())
    search = _post(api_client, auth, "/searches", search_body(device="myboard", flops_multipliers=[0.5, 1.0, 2.0]))
    profile = _fitted()
    base = default_base_flops(profile)
    assert base == profile.flops_for_latency(STM32F746G_DISCO.predicted_latency_s(BASE_FLOPS))
    assert 8_000_000 < base < 8_300_000  # twice as slow per MFlop, a smaller fixed cost: (0.9884 - 0.1) / 0.108
    assert (search["device"], search["base_flops"]) == ("myboard", base)
    assert search["device_profile"] == {"name": "myboard", "seconds_per_mflop": profile.seconds_per_mflop,
                                        "intercept_s": profile.intercept_s, "sram_bytes": 256 * 1024,
                                        "flash_bytes": 2 * 1024 * 1024}
    runs = search["runs"]
    assert [r["flops_threshold"] for r in runs] == [flops_threshold(m, base) for m in (0.5, 1.0, 2.0)]
    for run in runs:
        assert run["predicted_latency_budget_s"] == pytest.approx(profile.predicted_latency_s(run["flops_threshold"]))
    assert runs[1]["predicted_latency_budget_s"] == pytest.approx(0.9884, abs=1e-6)


def test_the_builtins_default_base_is_the_papers(api_client, auth):
    search = _post(api_client, auth, "/searches", search_body())
    assert search["base_flops"] == BASE_FLOPS == default_base_flops(STM32F746G_DISCO)


def test_an_explicit_base_is_kept_on_any_profile(api_client, auth):
    _post(api_client, auth, "/devices/calibrate", _calibration())
    search = _post(api_client, auth, "/searches", search_body(device="myboard", base_flops=5_000_000))
    assert [r["flops_threshold"] for r in search["runs"]] == [2_500_000, 5_000_000]


def test_a_board_too_slow_for_a_default_base_needs_one(api_client, auth, store):
    _post(api_client, auth, "/devices", _explicit("slow", intercept_s=1.5))
    before = row_counts(store.session_factory)
    response = api_client.post(f"{API}/searches", json=search_body(device="slow"), headers=auth)
    assert response.status_code == 422
    [error] = response.json()["detail"]
    assert error["loc"] == ["body", "base_flops"] and "give base_flops" in error["msg"]
    assert row_counts(store.session_factory) == before
    _post(api_client, auth, "/searches", search_body(device="slow", base_flops=2_000_000))


def test_candidates_record_the_profile_and_threshold_that_judged_them(api_client, auth, store):
    _post(api_client, auth, "/devices/calibrate", _calibration(sram_bytes=1024))  # no network fits 1 KiB of SRAM
    search = _post(api_client, auth, "/searches", search_body(device="myboard", flops_multipliers=[0.25, 1.0],
                                                                constraints=["latency"]))  # judged by Flops alone
    thresholds = {r["id"]: r["flops_threshold"] for r in search["runs"]}
    profile = _fitted()
    in_transaction(store.session_factory, lambda s: planner.start_search(s, search["id"]))
    page = api_client.get(f"{API}/searches/{search['id']}/candidates", params={"limit": 500}, headers=auth).json()
    assert page["total"] >= 2 * 3
    for candidate in page["items"]:
        assert candidate["judged_by"] == {"device": "myboard", "flops_threshold": thresholds[candidate["run"]]}
        assert candidate["predicted_latency_s"] == pytest.approx(profile.predicted_latency_s(candidate["flops"]))
        assert candidate["fits_device"] is False
        if candidate["status"] == "rejected":
            assert candidate["flops"] > thresholds[candidate["run"]]
        else:
            assert candidate["flops"] <= thresholds[candidate["run"]]
    first = page["items"][0]
    detail = api_client.get(f"{API}/searches/{search['id']}/candidates/{first['id']}", headers=auth).json()
    assert detail["judged_by"] == first["judged_by"] and detail["device"]["name"] == "myboard"


def test_a_search_on_a_profile_runs_to_the_end_and_its_profile_stays(api_client, auth, store):
    device = _post(api_client, auth, "/devices/calibrate", _calibration())
    search = _post(api_client, auth, "/searches", search_body(device="myboard"))
    drive(store.session_factory, search["id"], hashed_result)
    done = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()
    assert done["status"] == "succeeded"
    for run in done["runs"]:
        assert run["best"]["judged_by"] == {"device": "myboard", "flops_threshold": run["flops_threshold"]}
    recalibrated = _calibration(pairs=[(1_000_000, 0.2), (2_000_000, 0.3)])
    assert api_client.post(f"{API}/devices/calibrate", json=recalibrated, headers=auth).status_code == 409
    assert api_client.get(f"{API}/devices/myboard", headers=auth).json() == device
    assert api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["device_profile"] == done[
        "device_profile"]
    assert not math.isnan(done["runs"][0]["predicted_latency_budget_s"])
