"""The constraints a child must meet (search_space.constraints) and how every strategy applies them."""

from __future__ import annotations

import random

import pytest

import search_space.constraints as constraints_module
from search_space.arena import predicted_arena_bytes
from search_space.constraints import FLASH, LATENCY, SRAM, Figures, Limits
from search_space.cost import genome_flops
from search_space.devices import STM32F746G_DISCO, DeviceProfile
from search_space.genome import Genome
from search_space.mutation import ChildGenerationError, distinct_children, mutation_children, spawn_children
from search_space.space import DEFAULT_SPACE, minimal_parent, random_genome
from search_space.strategies import STRATEGIES, Admitting, random_children
from search_space.tflite_size import predicted_tflite_bytes
from testkit.limits import flops_only

TINY = DeviceProfile("tiny", seconds_per_mflop=0.054, intercept_s=0.2648, sram_bytes=32 * 1024,
                     flash_bytes=1024 * 1024)
"""A board of 32 KiB of SRAM: the smallest network's fp32 arena (49,477 bytes) does not fit, its int8 one does."""
START = minimal_parent()
MINIMAL_FP32_ARENA = 49_477


def _big_but_fast() -> Genome:
    """A genome under 13.4 MFlops whose int8 arena is over 32 KiB."""
    rng = random.Random(0)
    while True:
        g = random_genome(rng)
        if genome_flops(g) <= 13_400_000 and predicted_arena_bytes(g, "int8") > TINY.sram_bytes:
            return g


def test_the_defaults_are_every_constraint_at_int8() -> None:
    limits = Limits.on(STM32F746G_DISCO, 13_400_000)
    assert (limits.precision, limits.constraints) == ("int8", (LATENCY, SRAM, FLASH))
    assert (limits.sram_bytes, limits.flash_bytes) == (320 * 1024, 1024 * 1024)


def test_the_defaults_reject_a_child_over_sram_with_both_figures() -> None:
    genome = _big_but_fast()
    arena = predicted_arena_bytes(genome, "int8")
    broken = Limits.on(TINY, 13_400_000).violation(genome)
    assert broken is not None and (broken.constraint, broken.value, broken.limit) == (SRAM, arena, 32_768)
    assert broken.reason == f"sram: {arena:,} > 32,768 bytes (int8 arena)"
    assert Limits.on(TINY, 13_400_000, constraints=[LATENCY]).violation(genome) is None  # the paper's search


def test_flash_is_judged_on_the_predicted_tflite_at_the_precision() -> None:
    genome = _big_but_fast()  # big enough that its int8 weights outweigh the int8 file's quantization parameters
    size = predicted_tflite_bytes(genome, "fp32")
    assert predicted_tflite_bytes(genome, "int8") < size - 1
    small_flash = DeviceProfile("small-flash", 0.054, 0.2648, sram_bytes=10**9, flash_bytes=size - 1)
    broken = Limits.on(small_flash, 10**12, "fp32").violation(genome)
    assert broken is not None and broken.constraint == FLASH
    assert broken.reason == f"flash: {size:,} > {size - 1:,} bytes (fp32 .tflite)"
    assert Limits.on(small_flash, 10**12, "int8").violation(genome) is None


def test_the_first_broken_constraint_in_order_is_named_and_over_flops_costs_no_arena(monkeypatch) -> None:
    genome = _big_but_fast()
    limits = Limits.on(TINY, genome_flops(genome) - 1, constraints=[FLASH, SRAM, LATENCY])
    assert limits.constraints == (LATENCY, SRAM, FLASH)

    def no_arena(*args: object) -> int:
        raise AssertionError("the arena was predicted for a genome over its threshold")

    monkeypatch.setattr(constraints_module, "predicted_arena_bytes", no_arena)
    broken = limits.violation(genome)
    assert broken is not None and broken.constraint == LATENCY
    assert broken.reason == f"flops_over_threshold: {genome_flops(genome)} > {genome_flops(genome) - 1} flops"


def test_figures_are_worked_out_once_and_fits_device_needs_both_memories() -> None:
    figures = Figures(START, "fp32")
    assert figures.arena_bytes == MINIMAL_FP32_ARENA == predicted_arena_bytes(START, "fp32")
    assert figures.tflite_bytes == predicted_tflite_bytes(START, "fp32") and figures.flops == genome_flops(START)
    assert Limits.on(STM32F746G_DISCO, 1, "fp32").fits_device(figures)  # whatever the threshold
    assert not Limits.on(TINY, 10**12, "fp32").fits_device(figures)
    assert Limits.on(TINY, 10**12, "int8").fits_device(Figures(START, "int8"))


def test_limits_refuse_what_is_not_registered() -> None:
    with pytest.raises(ValueError, match="precision: must be one of int8, fp32"):
        Limits.on(TINY, 1, "fp16")
    with pytest.raises(ValueError, match="constraint: must be one of latency, sram, flash"):
        Limits.on(TINY, 1, constraints=[LATENCY, "ram"])


def test_spawning_under_the_defaults_rejects_over_sram_and_records_it() -> None:
    sram = MINIMAL_FP32_ARENA + 100  # the start genome fits, many of its mutations do not
    board = DeviceProfile("board", 0.054, 0.2648, sram_bytes=sram, flash_bytes=1024 * 1024)
    limits = Limits.on(board, 10**12, "fp32")
    fitting = distinct_children(START, DEFAULT_SPACE, limits)
    assert 0 < fitting < distinct_children(START, DEFAULT_SPACE, flops_only(10**12)) == len(
        mutation_children(START, DEFAULT_SPACE))
    off = spawn_children(START, DEFAULT_SPACE, fitting, limits, random.Random(0), max_attempts=10_000)
    assert all(predicted_arena_bytes(c.genome, "fp32") <= sram for c in off.children)
    assert off.rejected and all(r.constraint == SRAM for r in off.rejected)
    for r in off.rejected:
        assert r.reason == f"sram: {predicted_arena_bytes(r.genome, 'fp32'):,} > {sram:,} bytes (fp32 arena)"
    with pytest.raises(ChildGenerationError, match=r"children under 1000000000000 flops that fit the device's "
                       rf"{sram:,} bytes of SRAM with an fp32 arena and fit the device's 1,048,576 bytes of flash "
                       r"as an fp32 .tflite after 10000 mutations .*distinct genomes rejected: \d+ sram\)"):
        spawn_children(START, DEFAULT_SPACE, fitting + 1, limits, random.Random(0), max_attempts=10_000)


def test_random_sampling_applies_every_constraint_for_free() -> None:
    limits = Limits.on(STM32F746G_DISCO, 13_400_000)  # about 1 in 5 uniform draws under it is over 320 KiB in int8
    off = random_children(DEFAULT_SPACE, 8, limits, random.Random(0))
    assert all(limits.violation(c.genome) is None for c in off.children)
    assert {r.constraint for r in off.rejected} == {LATENCY, SRAM}


def _admitting(device: DeviceProfile, precision: str, children: int = 4,
               constraints: tuple[str, ...] = (LATENCY, SRAM, FLASH)) -> Admitting:
    runs = [(m, Limits.on(device, round(13_400_000 * m), precision, constraints)) for m in (0.25, 1.0)]
    return Admitting(space=DEFAULT_SPACE, start=START, children=children, mutation="step", runs=runs)


@pytest.mark.parametrize("strategy", ["evolution", "random", "aging"])
def test_admission_refuses_a_memory_not_even_the_smallest_network_fits(strategy: str) -> None:
    problems = STRATEGIES.get(strategy).admission(_admitting(TINY, "fp32"))
    assert problems == [(("constraints",), "sram: the smallest network of this search space needs a 49,477-byte "
                         "fp32 arena, over the device's 32,768 bytes")]
    assert STRATEGIES.get(strategy).admission(_admitting(TINY, "int8")) == []
    assert STRATEGIES.get(strategy).admission(_admitting(TINY, "fp32", constraints=(LATENCY,))) == []


def test_evolution_counts_only_the_mutations_within_every_constraint() -> None:
    sram = MINIMAL_FP32_ARENA + 100
    board = DeviceProfile("board", 0.054, 0.2648, sram_bytes=sram, flash_bytes=1024 * 1024)
    fitting = distinct_children(START, DEFAULT_SPACE, Limits.on(board, 13_400_000, "fp32"))
    evolution = STRATEGIES.get("evolution")
    assert evolution.admission(_admitting(board, "fp32", children=fitting)) == []
    problems = evolution.admission(_admitting(board, "fp32", children=fitting + 1))
    assert [loc for loc, _ in problems] == [("constraints",), ("constraints",)]
    assert problems[1][1] == (f"sram: multiplier 1.0: only {fitting} distinct mutations of the start genome "
                              f"{START.canonical()} under its threshold fit the device's {sram:,} bytes of SRAM "
                              f"with an fp32 arena ({fitting + 1} children asked for)")
