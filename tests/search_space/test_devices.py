"""Device profiles: eq. 4, its inverse, thresholds, memory fit and least-squares calibration."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from search_space.cost import Cost
from search_space.devices import (
    BASE_FLOPS,
    BASE_LATENCY_S,
    DEFAULT_DEVICE,
    DEVICES,
    PAPER_MULTIPLIERS,
    STM32F746G_DISCO,
    DeviceProfile,
    default_base_flops,
    fit_profile,
    flops_threshold,
    get_device,
)

BOARD = STM32F746G_DISCO


def test_default_board_is_the_papers() -> None:
    assert DEFAULT_DEVICE == "stm32f746g-disco"
    assert get_device(DEFAULT_DEVICE) is BOARD is DEVICES["stm32f746g-disco"]
    assert BOARD.seconds_per_mflop == 0.054
    assert BOARD.intercept_s == 0.2648
    assert BOARD.sram_bytes == 320 * 1024 == 327_680
    assert BOARD.flash_bytes == 1024 * 1024 == 1_048_576


def test_unknown_device() -> None:
    with pytest.raises(ValueError, match=r"device: unknown device 'esp32'; known: stm32f746g-disco"):
        get_device("esp32")


@pytest.mark.parametrize(
    ("flops", "latency"),
    [
        (0, 0.2648),
        (1_000_000, 0.054 + 0.2648),
        (13_400_000, 13.4 * 0.054 + 0.2648),  # the base threshold: 0.9884 s, "about 1 s"
        (80_400_000, 80.4 * 0.054 + 0.2648),  # 6 x base
    ],
)
def test_eq4(flops: int, latency: float) -> None:
    assert BOARD.predicted_latency_s(flops) == pytest.approx(latency, rel=1e-12, abs=1e-12)


def test_base_flops_is_about_one_second() -> None:
    assert BASE_FLOPS == 13_400_000
    assert BOARD.predicted_latency_s(BASE_FLOPS) == pytest.approx(0.9884, abs=1e-9)


def test_flops_for_latency_inverts_eq4() -> None:
    # (1.0 - 0.2648) / 0.054 = 13.6148148... MFlops
    assert BOARD.flops_for_latency(1.0) == 13_614_814
    assert BOARD.flops_for_latency(0.054 * 10 + 0.2648) in (10_000_000, 9_999_999)
    assert BOARD.predicted_latency_s(BOARD.flops_for_latency(1.0)) <= 1.0 < BOARD.predicted_latency_s(13_614_815)


@pytest.mark.parametrize("latency", [16.5296, 17.0021, 15.8357])
def test_flops_for_latency_is_exact_where_plain_division_rounds_the_wrong_way(latency: float) -> None:
    # For these budgets int((L - b) / a * 1e6) is one off in floating point.
    flops = BOARD.flops_for_latency(latency)
    assert BOARD.predicted_latency_s(flops) <= latency < BOARD.predicted_latency_s(flops + 1)


@settings(max_examples=500, deadline=None)
@given(st.floats(min_value=0.27, max_value=60.0))
def test_flops_for_latency_is_the_largest_within_the_budget(latency: float) -> None:
    flops = BOARD.flops_for_latency(latency)
    assert flops >= 0
    assert BOARD.predicted_latency_s(flops) <= latency < BOARD.predicted_latency_s(flops + 1)


@pytest.mark.parametrize("latency", [0.2648, 0.1, 0.0, -1.0])
def test_flops_for_latency_below_the_fixed_cost(latency: float) -> None:
    with pytest.raises(ValueError, match=r"is not above the board's fixed cost of 0\.2648 s"):
        BOARD.flops_for_latency(latency)


@pytest.mark.parametrize("latency", [math.nan, math.inf])
def test_flops_for_latency_refuses_non_finite(latency: float) -> None:
    with pytest.raises(ValueError, match="latency_s: must be a finite number"):
        BOARD.flops_for_latency(latency)


@pytest.mark.parametrize("multiplier", PAPER_MULTIPLIERS)
def test_flops_threshold_is_base_times_multiplier(multiplier: float) -> None:
    assert flops_threshold(multiplier) == round(13_400_000 * multiplier)
    assert flops_threshold(multiplier, 1_000_000) == round(1_000_000 * multiplier)


def test_flops_threshold_values() -> None:
    assert flops_threshold(1) == 13_400_000
    assert flops_threshold(0.25) == 3_350_000
    assert flops_threshold(0.33) == 4_422_000
    assert flops_threshold(6) == 80_400_000
    assert flops_threshold(2.0, base_flops=5_000_001) == 10_000_002
    assert isinstance(flops_threshold(0.33), int)


@pytest.mark.parametrize("multiplier", [0.24, 0.0, -1.0, 6.01, 10.0, math.nan, math.inf])
def test_flops_threshold_outside_the_multiplier_range(multiplier: float) -> None:
    with pytest.raises(ValueError, match=r"multiplier: must be between 0.25 and 6.0"):
        flops_threshold(multiplier)


@pytest.mark.parametrize("base", [0, -13_400_000])
def test_flops_threshold_needs_a_positive_base(base: int) -> None:
    with pytest.raises(ValueError, match="base_flops: must be positive"):
        flops_threshold(1.0, base)


def test_paper_multipliers() -> None:
    assert PAPER_MULTIPLIERS == (0.25, 0.33, 0.5, 1.0, 2.0, 4.0, 6.0)


def test_fits_internal_memory() -> None:
    def cost(peak: int, flash: int) -> Cost:
        return Cost(flops=0, params=flash // 4, flash_bytes=flash, peak_ram_bytes=peak, mask_size=1)

    assert BOARD.fits(cost(320 * 1024, 1024 * 1024))
    assert not BOARD.fits(cost(320 * 1024 + 4, 1024))
    assert not BOARD.fits(cost(1024, 1024 * 1024 + 4))


def test_profile_validation() -> None:
    with pytest.raises(ValueError, match="seconds_per_mflop: must be positive"):
        DeviceProfile("x", 0.0, 0.1, 1, 1)
    with pytest.raises(ValueError, match="sram_bytes and flash_bytes: must be positive"):
        DeviceProfile("x", 0.05, 0.1, 0, 1)
    with pytest.raises(ValueError, match="sram_bytes and flash_bytes: must be positive"):
        DeviceProfile("x", 0.05, 0.1, 1, -1)


# -- calibration ------------------------------------------------------------------------------


def test_fit_recovers_an_exact_line() -> None:
    points = [(f, f / 1e6 * 0.054 + 0.2648) for f in (1e6, 5e6, 13.4e6, 40e6, 120e6)]
    fit = fit_profile("board", points)
    assert fit.profile.seconds_per_mflop == pytest.approx(0.054, rel=1e-9)
    assert fit.profile.intercept_s == pytest.approx(0.2648, rel=1e-9)
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)
    assert fit.max_abs_error_s == pytest.approx(0.0, abs=1e-9)
    assert fit.n_points == 5
    assert fit.profile.name == "board"
    assert (fit.profile.sram_bytes, fit.profile.flash_bytes) == (BOARD.sram_bytes, BOARD.flash_bytes)


def test_fit_recovers_slope_and_intercept_from_noisy_points() -> None:
    rng = random.Random(0)
    slope, intercept, noise = 0.031, 0.5, 0.02
    flops = [rng.uniform(1e6, 300e6) for _ in range(200)]
    points = [(f, slope * f / 1e6 + intercept + rng.gauss(0, noise)) for f in flops]
    fit = fit_profile("noisy", points, sram_bytes=512 * 1024, flash_bytes=2 * 1024 * 1024)
    assert fit.profile.seconds_per_mflop == pytest.approx(slope, rel=0.01)
    assert fit.profile.intercept_s == pytest.approx(intercept, abs=0.01)
    assert 0.99 < fit.r_squared < 1.0
    residuals = [t - fit.profile.predicted_latency_s(f) for f, t in points]
    assert fit.max_abs_error_s == pytest.approx(max(abs(r) for r in residuals), rel=1e-9)
    assert noise < fit.max_abs_error_s < 5 * noise
    # R^2 = 1 - SS_res / SS_tot, recomputed here
    mean_t = sum(t for _, t in points) / len(points)
    r2 = 1 - sum(r * r for r in residuals) / sum((t - mean_t) ** 2 for _, t in points)
    assert fit.r_squared == pytest.approx(r2, rel=1e-9)
    assert (fit.profile.sram_bytes, fit.profile.flash_bytes) == (512 * 1024, 2 * 1024 * 1024)


def test_fit_with_two_points_is_the_line_through_them() -> None:
    fit = fit_profile("two", [(2e6, 1.0), (4e6, 1.5)])
    assert fit.profile.seconds_per_mflop == pytest.approx(0.25)
    assert fit.profile.intercept_s == pytest.approx(0.5)
    assert fit.n_points == 2


@pytest.mark.parametrize("points", [[], [(1e6, 0.3)]])
def test_fit_needs_two_points(points: list[tuple[float, float]]) -> None:
    with pytest.raises(ValueError, match="measurements: need at least 2"):
        fit_profile("x", points)


def test_fit_refuses_constant_flops() -> None:
    with pytest.raises(ValueError, match="all pairs have the same flops"):
        fit_profile("x", [(5e6, 0.4), (5e6, 0.5), (5e6, 0.6)])


@pytest.mark.parametrize("points", [[(1e6, 2.0), (5e6, 1.0)], [(1e6, 1.0), (5e6, 1.0)]])
def test_fit_refuses_a_line_that_does_not_grow(points: list[tuple[float, float]]) -> None:
    with pytest.raises(ValueError, match="measurements: the fitted latency does not grow with flops"):
        fit_profile("x", points)


# -- the default base on any board ---------------------------------------------------------
def test_the_default_base_on_the_papers_board_is_the_papers() -> None:
    assert BASE_LATENCY_S == BOARD.predicted_latency_s(BASE_FLOPS) == pytest.approx(0.9884)
    assert default_base_flops(BOARD) == BASE_FLOPS


@pytest.mark.parametrize(("slope", "intercept"), [(0.108, 0.1), (0.027, 0.2648), (0.5, 0.9), (1e-6, 0.0)])
def test_the_default_base_is_the_most_the_board_runs_within_the_papers_latency(slope: float, intercept: float) -> None:
    board = DeviceProfile("b", slope, intercept, 1, 1)
    base = default_base_flops(board)
    assert base == board.flops_for_latency(BASE_LATENCY_S)
    assert board.predicted_latency_s(base) <= BASE_LATENCY_S < board.predicted_latency_s(base + 1)


@pytest.mark.parametrize(("slope", "intercept", "why"), [
    (0.054, 0.9884, "is not under the base latency"),
    (0.054, 2.0, "is not under the base latency"),
    (1e-9, 0.0, "outside"),
    (1e6, 0.0, "outside"),
])
def test_no_default_base_where_the_board_gives_none(slope: float, intercept: float, why: str) -> None:
    with pytest.raises(ValueError, match=f"base_flops: .*{why}.*give base_flops"):
        default_base_flops(DeviceProfile("b", slope, intercept, 1, 1))
