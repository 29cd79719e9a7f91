"""A final model fits its device on what TensorFlow Lite Micro measured, not on what was predicted.

The slow end-to-end test (tests/e2e/test_search.py) checks the rule on a real export; here the
measured and the predicted figures disagree on purpose, on either side of the device's limits.
The file at the search's precision is the deliverable: ``final.deliverable`` says whether it fits,
and where the measured figures contradict the ones the search predicted for the candidate.
"""

from __future__ import annotations

from typing import Any

import pytest

from core.artifacts import TFLITE_ARTIFACTS
from search_space.arena import predicted_arena_bytes
from search_space.devices import STM32F746G_DISCO
from search_space.genome import Genome
from search_space.precisions import FP32, INT8, PRECISIONS
from search_space.tflite_size import predicted_tflite_bytes
from testkit.factories import add_final, add_generation
from tests.server.api.helpers import API, search_body

SRAM, FLASH = STM32F746G_DISCO.sram_bytes, STM32F746G_DISCO.flash_bytes
PREDICTED = {"peak_ram_bytes": 1000, "flash_bytes": 1000, "fp32_arena_bytes": 1000, "int8_arena_bytes": 1000}
"""The worker's own predicted block (``final.predicted``), beside the point of these tests."""


def _exported(measured: dict[str, dict[str, int]], predicted: dict[str, int]) -> dict[str, Any]:
    """Final metrics as the worker reports a TFLite export (worker/final_tflite.py), reduced to what the view reads."""
    return {"test_accuracy": {"mean": 0.8}, "f_beta_w": 0.7,
            "tflite": {"status": "exported", "measured": measured, "predicted": predicted}}


CASES = {
    # fp32's arena is one byte over the SRAM though predicted tiny; int8's fills it exactly though predicted 10x over
    "arena": ({"fp32": {"arena_bytes": SRAM + 1, "flash_bytes": 1000},
               "int8": {"arena_bytes": SRAM, "flash_bytes": 1000}},
              {"peak_ram_bytes": 1000, "flash_bytes": 1000, "fp32_arena_bytes": 1000, "int8_arena_bytes": 10 * SRAM},
              {"fp32": False, "int8": True}),
    # fp32's file is one byte over the flash though 4 x params was small; int8's fits though the prediction did not
    "flash": ({"fp32": {"arena_bytes": 1000, "flash_bytes": FLASH + 1},
               "int8": {"arena_bytes": 1000, "flash_bytes": FLASH}},
              {"peak_ram_bytes": 10 * SRAM, "flash_bytes": 1000, "fp32_arena_bytes": 1000, "int8_arena_bytes": 1000},
              {"fp32": False, "int8": True}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_measured_figures_decide_whether_a_final_model_fits(api_client, auth, store, case):
    measured, predicted, fits = CASES[case]
    search = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()
    run_id = search["runs"][0]["id"]
    add_generation(store.session_factory, run_id, 1, 7)
    add_final(store.session_factory, run_id, "succeeded", metrics=_exported(measured, predicted))
    final = api_client.get(f"{API}/searches/{search['id']}", headers=auth).json()["runs"][0]["final"]
    assert final["measured"] == measured and final["predicted"]["int8_arena_bytes"] == predicted["int8_arena_bytes"]
    assert final["fits_device"] == fits


@pytest.mark.parametrize("case", list(CASES))
def test_the_deliverable_is_the_file_at_the_searchs_precision(api_client, auth, store, case):
    measured, predicted, fits = CASES[case]
    for precision in PRECISIONS.names():
        search = api_client.post(f"{API}/searches", json=search_body(precision=precision), headers=auth).json()
        run_id = search["runs"][0]["id"]
        add_generation(store.session_factory, run_id, 1, 7)
        add_final(store.session_factory, run_id, "succeeded", metrics=_exported(measured, predicted))
        final = _final(api_client, auth, search["id"])
        kind = TFLITE_ARTIFACTS[precision]
        worked_out = {"contradictions": None, "predicted_arena_bytes": None, "predicted_tflite_bytes": None}
        assert final["deliverable"] | worked_out == {
            "precision": precision, "artifact": kind, "url": final["artifacts"][kind],
            "fits_device": fits[precision], "arena_bytes": measured[precision]["arena_bytes"],
            "flash_bytes": measured[precision]["flash_bytes"], **worked_out}
        assert final["fits_device"] == fits  # both files are still judged


def test_a_measurement_that_contradicts_the_prediction_is_said_with_both_figures(api_client, auth, store):
    search = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()  # int8, the default
    run_id = search["runs"][0]["id"]
    add_generation(store.session_factory, run_id, 1, 7)
    measured = {INT8: {"arena_bytes": SRAM + 4096, "flash_bytes": FLASH - 1}, FP32: {"arena_bytes": 1000,
                                                                                   "flash_bytes": 1000}}
    add_final(store.session_factory, run_id, "succeeded", metrics=_exported(measured, PREDICTED),
              predicted={"predicted_arena_bytes": SRAM - 4096, "predicted_tflite_bytes": FLASH + 1})
    deliverable = _final(api_client, auth, search["id"])["deliverable"]
    assert deliverable["fits_device"] is False
    assert (deliverable["predicted_arena_bytes"], deliverable["predicted_tflite_bytes"]) == (SRAM - 4096, FLASH + 1)
    assert deliverable["contradictions"] == [
        {"constraint": "sram", "measured_bytes": SRAM + 4096, "predicted_bytes": SRAM - 4096, "limit_bytes": SRAM,
         "message": "sram: measured 331,776-byte int8 arena > 327,680 bytes, predicted 323,584"},
        {"constraint": "flash", "measured_bytes": FLASH - 1, "predicted_bytes": FLASH + 1, "limit_bytes": FLASH,
         "message": "flash: measured 1,048,575-byte int8 .tflite <= 1,048,576 bytes, predicted 1,048,577"},
    ]


@pytest.mark.parametrize("tflite", [{"status": "unavailable", "reason": "no affnas[tflite] on this worker"},
                                    {"status": "failed", "error": "ValueError: the converter refused it"}])
def test_a_final_whose_files_were_not_measured_is_not_known_to_fit(api_client, auth, store, tflite):
    search = api_client.post(f"{API}/searches", json=search_body(), headers=auth).json()
    run_id = search["runs"][0]["id"]
    add_generation(store.session_factory, run_id, 1, 7)
    add_final(store.session_factory, run_id, "succeeded", metrics={"test_accuracy": {"mean": 0.8}, "tflite": tflite},
              predicted={"predicted_arena_bytes": 1000, "predicted_tflite_bytes": 1000})  # predicted to fit easily
    final = _final(api_client, auth, search["id"])
    assert final["fits_device"] is None and final["measured"] is None
    deliverable = final["deliverable"]
    assert (deliverable["fits_device"], deliverable["arena_bytes"], deliverable["url"]) == (None, None, None)
    assert deliverable["predicted_arena_bytes"] == 1000 and deliverable["contradictions"] == []


def test_a_final_still_training_names_its_deliverable_but_no_fit(api_client, auth, store):
    search = api_client.post(f"{API}/searches", json=search_body(precision=FP32), headers=auth).json()
    run_id = search["runs"][0]["id"]
    add_generation(store.session_factory, run_id, 1, 7)
    add_final(store.session_factory, run_id, "running")
    deliverable = _final(api_client, auth, search["id"])["deliverable"]
    assert (deliverable["precision"], deliverable["artifact"]) == (FP32, TFLITE_ARTIFACTS[FP32])
    assert deliverable["fits_device"] is None and deliverable["url"] is None


def test_a_candidate_recorded_without_a_prediction_has_it_worked_out(api_client, auth, store):
    search = api_client.post(f"{API}/searches", json=search_body(precision=FP32), headers=auth).json()
    run_id = search["runs"][0]["id"]
    add_generation(store.session_factory, run_id, 1, 7)  # candidates as recorded before predictions were
    candidate_id = add_final(store.session_factory, run_id, "succeeded", metrics=_exported(*CASES["flash"][:2]))
    final = _final(api_client, auth, search["id"])
    genome = Genome.from_dict(
        api_client.get(f"{API}/searches/{search['id']}/candidates/{candidate_id}", headers=auth).json()["genome"])
    deliverable = final["deliverable"]
    assert deliverable["predicted_arena_bytes"] == predicted_arena_bytes(genome, FP32)
    assert deliverable["predicted_tflite_bytes"] == predicted_tflite_bytes(genome, FP32) <= FLASH
    flash = [c for c in deliverable["contradictions"] if c["constraint"] == "flash"]  # fp32's file one byte over
    assert [c["message"] for c in flash] == [f"flash: measured {FLASH + 1:,}-byte fp32 .tflite > {FLASH:,} bytes, "
                                             f"predicted {deliverable['predicted_tflite_bytes']:,}"]


def _final(api_client: Any, auth: dict[str, str], search_id: int) -> dict[str, Any]:
    final: dict[str, Any] = api_client.get(f"{API}/searches/{search_id}", headers=auth).json()["runs"][0]["final"]
    return final
