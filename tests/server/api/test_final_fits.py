"""A final model fits its device on what TensorFlow Lite Micro measured, not on what was predicted.

The slow end-to-end test (tests/e2e/test_search.py) checks the rule on a real export; here the
measured and the predicted figures disagree on purpose, on either side of the device's limits.
"""

from __future__ import annotations

from typing import Any

import pytest

from search_space.devices import STM32F746G_DISCO
from testkit.factories import add_final, add_generation
from tests.server.api.helpers import API, search_body

SRAM, FLASH = STM32F746G_DISCO.sram_bytes, STM32F746G_DISCO.flash_bytes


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
