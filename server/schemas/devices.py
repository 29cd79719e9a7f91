"""Request and response bodies of ``/devices``: a board's Flops → latency model, given or calibrated.

A profile predicts ``latency_s = flops / 1e6 * seconds_per_mflop + intercept_s`` (the
paper's eq. 4 has 0.054 and 0.2648 for the STM32F746G-DISCO) and holds the board's SRAM
and flash. The bounds keep every derived number finite and every search's default base
threshold computable (:func:`search_space.devices.default_base_flops`); byte counts and
Flops are bounded by their 64-bit columns.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.schemas.common import FLOPS_TEXT, Out, StrictIn

INT64_MAX = 2**63 - 1
MAX_NAME_CHARS = 64
NAME_PATTERN = r"^[a-z0-9][a-z0-9._-]*$"
MIN_SECONDS_PER_MFLOP = 1e-9
MAX_SECONDS_PER_MFLOP = 1e3
MAX_INTERCEPT_S = 3600.0
"""The largest fixed cost of an inference a profile may have (a fitted one may be as far below 0), seconds."""
MAX_LATENCY_S = 86_400.0
MIN_MEASUREMENTS = 2
MAX_MEASUREMENTS = 10_000

DeviceName = Annotated[str, Field(
    strict=True, min_length=1, max_length=MAX_NAME_CHARS, pattern=NAME_PATTERN,
    description="Profile name: lowercase letters, digits, '.', '_' and '-', starting with a letter or digit; "
    "unique within the team and not a built-in's",
)]
SecondsPerMflop = Annotated[float, Field(
    strict=True, allow_inf_nan=False, ge=MIN_SECONDS_PER_MFLOP, le=MAX_SECONDS_PER_MFLOP,
    description="Slope of the Flops → latency model, seconds per MFlop",
)]
InterceptS = Annotated[float, Field(
    strict=True, allow_inf_nan=False, ge=0.0, le=MAX_INTERCEPT_S,
    description="Fixed cost of an inference, seconds",
)]
SramBytes = Annotated[int, Field(strict=True, ge=1, le=INT64_MAX, description="SRAM for activations, bytes")]
FlashBytes = Annotated[int, Field(strict=True, ge=1, le=INT64_MAX, description="Flash for weights, bytes")]

class DeviceOut(Out):
    name: str = Field(description="Device profile name")
    seconds_per_mflop: float = Field(description="Slope of the Flops → latency model, seconds per MFlop")
    intercept_s: float = Field(description="Fixed cost of an inference, seconds")
    sram_bytes: int = Field(description="SRAM for activations, bytes")
    flash_bytes: int = Field(description="Flash for weights, bytes")


class DeviceRequest(StrictIn):
    """A team's device profile, given by its latency model and memories."""

    name: DeviceName
    seconds_per_mflop: SecondsPerMflop
    intercept_s: InterceptS
    sram_bytes: SramBytes
    flash_bytes: FlashBytes


class Measurement(StrictIn):
    """One network measured on the board: its Flops and its inference latency."""

    flops: int = Field(strict=True, ge=1, le=INT64_MAX, description=FLOPS_TEXT)
    latency_s: float = Field(strict=True, allow_inf_nan=False, gt=0.0, le=MAX_LATENCY_S,
                             description="Measured inference latency, seconds")


class CalibrationRequest(StrictIn):
    """A team's device profile fitted by least squares to measured (flops, latency_s) pairs (the paper's Fig. 2)."""

    name: DeviceName
    sram_bytes: SramBytes
    flash_bytes: FlashBytes
    measurements: list[Measurement] = Field(
        min_length=MIN_MEASUREMENTS, max_length=MAX_MEASUREMENTS,
        description=f"{MIN_MEASUREMENTS} to {MAX_MEASUREMENTS:,} measured networks, of at least two different Flops "
        "(the request body limit, AFFNAS_MAX_REQUEST_BYTES, may allow fewer)",
    )

    def pairs(self) -> list[tuple[int, float]]:
        """The measurements as ``(flops, latency_s)`` pairs, in the order given."""
        return [(m.flops, m.latency_s) for m in self.measurements]


class SearchCalibrationRequest(StrictIn):
    """A team's device profile fitted to a search's board measurements (``POST /searches/{id}/calibrate``)."""

    name: DeviceName
    precision: Literal["fp32", "int8"] = Field(
        default="int8", description="Which of the final models' .tflite files' measurements to fit (default int8, "
        "what a microcontroller usually runs)")


class CalibrationOut(BaseModel):
    """How well a calibrated profile's line fits the measurements it was fitted to."""

    model_config = ConfigDict(frozen=True)

    n_points: int = Field(description="Measurements fitted")
    r_squared: float = Field(description="Coefficient of determination of the fit (1: every point on the line)")
    max_abs_error_s: float = Field(description="Largest |measured − predicted| latency over the measurements, seconds")
    measurements: list[Measurement] = Field(description="The measurements, as given")


class DeviceProfileOut(DeviceOut):
    """A device profile a search may name: a built-in (every team's) or one of the team's own."""

    builtin: bool = Field(description="Whether it is a built-in profile (visible to every team, never changed)")
    calibration: CalibrationOut | None = Field(description="The fit, for a profile calibrated from measurements "
                                               "(null: built-in or given explicitly)")
