"""``/searches/{id}/measurements`` and ``/searches/{id}/calibrate``: a search's final models measured on the board.

A search submitted with ``measure_on_board`` queues one measurement per final model and
precision; ``affnas board-agent`` takes them (docs/deploy.md). The measured
``(flops, latency_s)`` pairs can then calibrate a new device profile of the team's, the
paper's Fig. 2 fitted to the team's own board; profiles are immutable, so recalibrating
gives a new name that a later search names.
"""

from __future__ import annotations

from fastapi import APIRouter, status

from core.states import MeasurementStatus
from server.api.devices import DUPLICATE_RESPONSE, fit_calibration, taken
from server.api.errors import AUTH_RESPONSES, NOT_FOUND_RESPONSE, TOO_LARGE_RESPONSE, invalid, not_found
from server.api.params import SearchId
from server.deps import CurrentTeam, DeviceStoreDep, StoreDep
from server.schemas.devices import (
    MIN_MEASUREMENTS,
    CalibrationRequest,
    DeviceProfileOut,
    Measurement,
    SearchCalibrationRequest,
)
from server.schemas.measurements import BoardMeasurementOut
from server.store.devices import DuplicateDevice

router = APIRouter(prefix="/searches", tags=["board"], responses={**AUTH_RESPONSES, **NOT_FOUND_RESPONSE})


@router.get("/{search_id}/measurements", response_model=list[BoardMeasurementOut])
def list_measurements(search_id: SearchId, team: CurrentTeam, store: StoreDep) -> list[BoardMeasurementOut]:
    """Every board measurement of the search (at most two per run: fp32 and int8), oldest first."""
    rows = store.board_measurements(team.id, search_id)
    if rows is None:
        raise not_found(f"search {search_id} not found")
    return rows


@router.post("/{search_id}/calibrate", status_code=status.HTTP_201_CREATED, response_model=DeviceProfileOut,
             responses={**DUPLICATE_RESPONSE, **TOO_LARGE_RESPONSE})
def calibrate_from_search(search_id: SearchId, body: SearchCalibrationRequest, team: CurrentTeam, store: StoreDep,
                          devices: DeviceStoreDep) -> DeviceProfileOut:
    """A new profile of the team's fitted to the search's succeeded board measurements of one precision, with the
    search device's memories; 422 with fewer than two measurements of different Flops, 409 if the name is taken."""
    rows = store.board_measurements(team.id, search_id)
    device = store.search_device(team.id, search_id)
    if rows is None or device is None:
        raise not_found(f"search {search_id} not found")
    points = [Measurement(flops=m.flops, latency_s=m.latency_s) for m in rows
              if m.precision == body.precision and m.status == MeasurementStatus.SUCCEEDED and m.latency_s is not None]
    if len({p.flops for p in points}) < MIN_MEASUREMENTS:
        raise invalid(("body", "precision"), f"search {search_id} has {len(points)} succeeded {body.precision} board "
                      f"measurement(s) of {len({p.flops for p in points})} different Flops; a calibration needs "
                      f"{MIN_MEASUREMENTS} of different Flops (see GET /searches/{search_id}/measurements)",
                      body.precision)
    request = CalibrationRequest(name=body.name, sram_bytes=device.sram_bytes, flash_bytes=device.flash_bytes,
                                 measurements=points)
    fit = fit_calibration(request)
    try:
        return devices.create_device(team.id, fit.profile, fit, request.pairs())
    except DuplicateDevice as exc:
        raise taken(exc) from None
