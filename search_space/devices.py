"""Device profiles: the empirical Flops → latency model of a board and its memories.

The default profile is the paper's STM32F746G-DISCO (eq. 4)::

    latency_s = flops / 1e6 * 0.054 + 0.2648

A team can calibrate its own board with :func:`fit_profile` from measured
(flops, latency_s) pairs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from search_space.cost import Cost

BASE_FLOPS = 13_400_000
"""The paper's base threshold: about 1 s on the STM32F746G-DISCO."""
MIN_MULTIPLIER = 0.25
MAX_MULTIPLIER = 6.0
PAPER_MULTIPLIERS: tuple[float, ...] = (0.25, 0.33, 0.5, 1.0, 2.0, 4.0, 6.0)


@dataclass(frozen=True, slots=True)
class DeviceProfile:
    name: str
    seconds_per_mflop: float
    intercept_s: float
    sram_bytes: int
    flash_bytes: int

    def __post_init__(self) -> None:
        if self.seconds_per_mflop <= 0:
            raise ValueError(f"seconds_per_mflop: must be positive (got {self.seconds_per_mflop!r})")
        if self.sram_bytes <= 0 or self.flash_bytes <= 0:
            raise ValueError("sram_bytes and flash_bytes: must be positive")

    def predicted_latency_s(self, flops: int | float) -> float:
        return flops / 1e6 * self.seconds_per_mflop + self.intercept_s

    def flops_for_latency(self, latency_s: float) -> int:
        """The largest Flops whose predicted latency is within ``latency_s`` (eq. 4 inverted)."""
        if not math.isfinite(latency_s):
            raise ValueError(f"latency_s: must be a finite number of seconds (got {latency_s!r})")
        if latency_s <= self.intercept_s:
            raise ValueError(
                f"latency_s: {latency_s!r} s is not above the board's fixed cost of {self.intercept_s} s"
            )
        flops = int((latency_s - self.intercept_s) / self.seconds_per_mflop * 1e6)
        # The division can land one off either way in floating point; settle on the exact
        # largest value that predicted_latency_s keeps within the budget.
        while flops > 0 and self.predicted_latency_s(flops) > latency_s:
            flops -= 1
        while self.predicted_latency_s(flops + 1) <= latency_s:
            flops += 1
        return flops

    def fits(self, cost: Cost) -> bool:
        """Whether weights fit in flash and peak activations in SRAM (no external memory)."""
        return cost.peak_ram_bytes <= self.sram_bytes and cost.flash_bytes <= self.flash_bytes


STM32F746G_DISCO = DeviceProfile(
    name="stm32f746g-disco",
    seconds_per_mflop=0.054,
    intercept_s=0.2648,
    sram_bytes=320 * 1024,
    flash_bytes=1024 * 1024,
)
DEVICES: dict[str, DeviceProfile] = {STM32F746G_DISCO.name: STM32F746G_DISCO}
DEFAULT_DEVICE = STM32F746G_DISCO.name


def get_device(name: str) -> DeviceProfile:
    try:
        return DEVICES[name]
    except KeyError:
        raise ValueError(f"device: unknown device {name!r}; known: {', '.join(sorted(DEVICES))}") from None


BASE_LATENCY_S = STM32F746G_DISCO.predicted_latency_s(BASE_FLOPS)
"""The predicted latency of the paper's base on its board (0.9884 s): multiplier 1's budget on every board."""
MAX_DEFAULT_BASE_FLOPS = 10**13
"""The largest base :func:`default_base_flops` derives (a board that fast needs an explicit base)."""


def default_base_flops(device: DeviceProfile) -> int:
    """The base threshold on ``device`` when a search gives none: the most Flops it runs within BASE_LATENCY_S.

    That is :data:`BASE_FLOPS` on the STM32F746G-DISCO; a faster board gets a larger base, a
    slower one a smaller, so that multiplier 1 means about 1 s on the board a search names.
    """
    budget_s = BASE_LATENCY_S - device.intercept_s
    if not budget_s > 0:
        raise ValueError(f"base_flops: {device.name}'s fixed cost of {device.intercept_s!r} s is not under the "
                         f"base latency of {BASE_LATENCY_S!r} s; give base_flops")
    estimate = budget_s / device.seconds_per_mflop * 1e6
    if not 1 <= estimate <= MAX_DEFAULT_BASE_FLOPS:
        raise ValueError(f"base_flops: {device.name} runs about {estimate:.3g} flops within the base latency of "
                         f"{BASE_LATENCY_S!r} s, outside [1, {MAX_DEFAULT_BASE_FLOPS:.0e}]; give base_flops")
    return device.flops_for_latency(BASE_LATENCY_S)


def flops_threshold(multiplier: float, base_flops: int = BASE_FLOPS) -> int:
    """A run's Flops threshold: ``base_flops * multiplier`` (multiplier in [0.25, 6])."""
    if not MIN_MULTIPLIER <= multiplier <= MAX_MULTIPLIER:
        raise ValueError(f"multiplier: must be between {MIN_MULTIPLIER} and {MAX_MULTIPLIER} (got {multiplier!r})")
    if base_flops <= 0:
        raise ValueError(f"base_flops: must be positive (got {base_flops!r})")
    return round(base_flops * multiplier)


@dataclass(frozen=True, slots=True)
class ProfileFit:
    profile: DeviceProfile
    r_squared: float
    max_abs_error_s: float
    n_points: int


def fit_profile(
    name: str,
    measurements: Sequence[tuple[float, float]],
    sram_bytes: int = STM32F746G_DISCO.sram_bytes,
    flash_bytes: int = STM32F746G_DISCO.flash_bytes,
) -> ProfileFit:
    """Least-squares fit of ``latency_s = a * flops/1e6 + b`` from (flops, latency_s) pairs."""
    if len(measurements) < 2:
        raise ValueError(f"measurements: need at least 2 (flops, latency_s) pairs (got {len(measurements)})")
    xs = [f / 1e6 for f, _ in measurements]
    ys = [t for _, t in measurements]
    n = len(xs)
    mean_x, mean_y = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mean_x) ** 2 for x in xs)
    if sxx == 0:
        raise ValueError("measurements: all pairs have the same flops; the slope is undetermined")
    sxy = sum((x - mean_x) * (y - mean_y) for x, y in zip(xs, ys, strict=True))
    slope = sxy / sxx
    intercept = mean_y - slope * mean_x
    residuals = [y - (slope * x + intercept) for x, y in zip(xs, ys, strict=True)]
    ss_res = sum(r * r for r in residuals)
    ss_tot = sum((y - mean_y) ** 2 for y in ys)
    r_squared = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    if not slope > 0:
        raise ValueError(
            f"measurements: the fitted latency does not grow with flops (slope {slope!r} s/MFlop); "
            "a Flops threshold cannot be derived from it"
        )
    profile = DeviceProfile(
        name=name, seconds_per_mflop=slope, intercept_s=intercept, sram_bytes=sram_bytes, flash_bytes=flash_bytes
    )
    return ProfileFit(profile=profile, r_squared=r_squared, max_abs_error_s=max(abs(r) for r in residuals), n_points=n)
