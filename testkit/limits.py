"""Run limits the tests and benchmarks name: a Flops threshold alone, as the paper (and every pinned genome) judges."""

from __future__ import annotations

from search_space.constraints import LATENCY, Limits
from search_space.devices import STM32F746G_DISCO, DeviceProfile


def flops_only(flops_threshold: int, device: DeviceProfile = STM32F746G_DISCO) -> Limits:
    """The limits of a run judged by ``flops_threshold`` alone (constraints ``["latency"]``) on ``device``."""
    return Limits.on(device, flops_threshold, constraints=[LATENCY])
