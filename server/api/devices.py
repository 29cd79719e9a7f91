"""``/devices``: the device profiles a search may name; a team gives or calibrates its own boards.

Built-in profiles are every team's and never change; a team's own are visible to it only
(another team's name is unknown here: a 404, and a 422 when a search names it). Profiles
are immutable: a name already taken by the team, or a built-in's, is a 409.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, status

from search_space.devices import DeviceProfile, ProfileFit, fit_profile
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, TOO_LARGE_RESPONSE, conflict, invalid, not_found
from server.deps import CurrentTeam, DeviceStoreDep
from server.schemas.common import ErrorOut
from server.schemas.devices import (
    MAX_INTERCEPT_S,
    MAX_NAME_CHARS,
    MAX_SECONDS_PER_MFLOP,
    MIN_SECONDS_PER_MFLOP,
    NAME_PATTERN,
    CalibrationRequest,
    DeviceProfileOut,
    DeviceRequest,
)
from server.store.devices import DuplicateDevice

router = APIRouter(prefix="/devices", tags=["devices"], responses=AUTH_RESPONSES)

DUPLICATE_RESPONSE: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorOut, "description": "The team already has a profile of that name, or it is a built-in's",
          "content": {"application/json": {"example": {
              "detail": "the team already has a device profile named 'myboard'; profiles never change, so give a "
                        "new one another name (e.g. a version suffix)"}}}},
}
DeviceNamePath = Annotated[str, Path(min_length=1, max_length=MAX_NAME_CHARS, pattern=NAME_PATTERN,
                                     description="Device profile name")]


@router.get("", response_model=list[DeviceProfileOut])
def list_devices(team: CurrentTeam, devices: DeviceStoreDep) -> list[DeviceProfileOut]:
    """The device profiles a search may name: the built-ins, then the team's own, each by name."""
    return devices.list_devices(team.id)


@router.get("/{name}", response_model=DeviceProfileOut, responses=NOT_FOUND_RESPONSE)
def get_device(name: DeviceNamePath, team: CurrentTeam, devices: DeviceStoreDep) -> DeviceProfileOut:
    """One device profile: a built-in or the team's own, with its fit when it was calibrated."""
    device = devices.get_device(team.id, name)
    if device is None:
        raise not_found(f"device profile {name!r} not found")
    return device


@router.post("", status_code=status.HTTP_201_CREATED, response_model=DeviceProfileOut,
             responses={**DUPLICATE_RESPONSE, **TOO_LARGE_RESPONSE})
def create_device(body: DeviceRequest, team: CurrentTeam, devices: DeviceStoreDep) -> DeviceProfileOut:
    """Add a profile of the team's given by its latency model and memories; 409 if the name is taken."""
    profile = DeviceProfile(name=body.name, seconds_per_mflop=body.seconds_per_mflop, intercept_s=body.intercept_s,
                            sram_bytes=body.sram_bytes, flash_bytes=body.flash_bytes)
    try:
        return devices.create_device(team.id, profile)
    except DuplicateDevice as exc:
        raise taken(exc) from None


@router.post("/calibrate", status_code=status.HTTP_201_CREATED, response_model=DeviceProfileOut,
             responses={**DUPLICATE_RESPONSE, **TOO_LARGE_RESPONSE})
def calibrate_device(body: CalibrationRequest, team: CurrentTeam, devices: DeviceStoreDep) -> DeviceProfileOut:
    """Add a profile of the team's fitted to measured (flops, latency_s) pairs by least squares, with R² and
    the worst error; 422 if the line does not rise with Flops, 409 if the name is taken."""
    fit = fit_calibration(body)
    try:
        return devices.create_device(team.id, fit.profile, fit, body.pairs())
    except DuplicateDevice as exc:
        raise taken(exc) from None


def fit_calibration(body: CalibrationRequest) -> ProfileFit:
    """:func:`search_space.devices.fit_profile` of the body, within the bounds of a given profile; else a 422."""
    loc = ("body", "measurements")
    try:
        fit = fit_profile(body.name, body.pairs(), sram_bytes=body.sram_bytes, flash_bytes=body.flash_bytes)
    except ValueError as exc:
        raise invalid(loc, str(exc).removeprefix("measurements: ")) from None
    slope, intercept = fit.profile.seconds_per_mflop, fit.profile.intercept_s
    if not MIN_SECONDS_PER_MFLOP <= slope <= MAX_SECONDS_PER_MFLOP:
        raise invalid(loc, f"the fitted slope of {slope!r} s/MFlop is outside [{MIN_SECONDS_PER_MFLOP}, "
                      f"{MAX_SECONDS_PER_MFLOP}]")
    if not abs(intercept) <= MAX_INTERCEPT_S:
        raise invalid(loc, f"the fitted fixed cost of {intercept!r} s is outside ±{MAX_INTERCEPT_S} s")
    if not (math.isfinite(fit.r_squared) and math.isfinite(fit.max_abs_error_s)):
        raise invalid(loc, "the fit's statistics are not finite numbers")
    return fit


def taken(exc: DuplicateDevice) -> HTTPException:
    return conflict(str(exc))
