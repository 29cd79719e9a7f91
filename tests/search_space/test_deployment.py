"""search_space.deployment: a deliverable fits on its measured figures and says where they contradict the prediction."""

from __future__ import annotations

import pytest

from search_space.arena import predicted_arena_bytes
from search_space.constraints import FLASH, SRAM
from search_space.deployment import Predicted, contradictions, fits_device, predicted_at
from search_space.devices import STM32F746G_DISCO
from search_space.precisions import FP32, INT8
from search_space.tflite_size import predicted_tflite_bytes
from testkit.genomes import HAND

SRAM_BYTES, FLASH_BYTES = STM32F746G_DISCO.sram_bytes, STM32F746G_DISCO.flash_bytes


def test_the_message_of_an_arena_over_the_sram_predicted_within_gives_both_figures():
    [found] = contradictions(INT8, 1_108_480, 20_000, 300_000, 20_000, STM32F746G_DISCO)
    assert (found.constraint, found.measured_bytes, found.predicted_bytes, found.limit_bytes) == (
        SRAM, 1_108_480, 300_000, SRAM_BYTES)
    assert found.message == "sram: measured 1,108,480-byte int8 arena > 327,680 bytes, predicted 300,000"


def test_a_file_within_the_flash_predicted_over_it_is_a_contradiction_too():
    [found] = contradictions(FP32, 1000, FLASH_BYTES, 1000, FLASH_BYTES + 1, STM32F746G_DISCO)
    assert found.constraint == FLASH
    assert found.message == "flash: measured 1,048,576-byte fp32 .tflite <= 1,048,576 bytes, predicted 1,048,577"


@pytest.mark.parametrize(("measured", "predicted"), [
    ((SRAM_BYTES, FLASH_BYTES), (SRAM_BYTES - 100, 10)),  # both fit, whatever the figures
    ((SRAM_BYTES + 1, FLASH_BYTES + 1), (10 * SRAM_BYTES, 2 * FLASH_BYTES)),  # both over, as predicted
    ((SRAM_BYTES + 1, FLASH_BYTES + 1), (None, None)),  # nothing predicted: nothing to contradict
])
def test_figures_on_the_same_side_of_the_limit_contradict_nothing(measured, predicted):
    assert contradictions(INT8, *measured, *predicted, STM32F746G_DISCO) == ()


def test_both_memories_contradicted_come_sram_first():
    found = contradictions(INT8, SRAM_BYTES + 1, FLASH_BYTES + 1, SRAM_BYTES, FLASH_BYTES, STM32F746G_DISCO)
    assert [c.constraint for c in found] == [SRAM, FLASH]
    assert all(c.message.startswith(f"{c.constraint}: measured ") for c in found)


@pytest.mark.parametrize(("arena", "file", "fits"), [
    (SRAM_BYTES, FLASH_BYTES, True), (SRAM_BYTES + 1, 10, False), (10, FLASH_BYTES + 1, False)])
def test_a_file_fits_when_its_arena_is_within_the_sram_and_the_file_within_the_flash(arena, file, fits):
    assert fits_device(arena, file, STM32F746G_DISCO) is fits


def test_the_prediction_is_the_candidates_recorded_one_else_worked_out():
    genome = HAND
    assert predicted_at(genome, INT8, 123, 456) == Predicted(arena_bytes=123, tflite_bytes=456)
    worked_out = predicted_at(genome, INT8)
    assert worked_out == Predicted(arena_bytes=predicted_arena_bytes(genome, INT8),
                                   tflite_bytes=predicted_tflite_bytes(genome, INT8))
    assert predicted_at(genome, INT8, 123) == Predicted(arena_bytes=123, tflite_bytes=worked_out.tflite_bytes)
    assert predicted_at(genome, INT8, None, 456) == Predicted(arena_bytes=worked_out.arena_bytes, tflite_bytes=456)
    fp32 = predicted_at(genome, FP32)  # at the precision asked for
    assert fp32 == Predicted(arena_bytes=predicted_arena_bytes(genome, FP32),
                             tflite_bytes=predicted_tflite_bytes(genome, FP32)) != worked_out
