"""Device profiles as a team sees them: the built-ins, and the team's own; each method is one transaction.

- A built-in profile (:data:`search_space.devices.DEVICES`) is visible to every team and never
  changes; its row (``team_id`` NULL) is the snapshot a search's ``device_id`` points at,
  written by :func:`core.planner.create_search` when a search first names it.
- A team's own profile is a row with its ``team_id``, visible to that team only (to any
  other it is an unknown name). Its name is unique within the team and never a built-in's.
- Rows are written once and never updated, so a profile cannot change under the searches
  that use it: a new calibration of the same board takes a new name (``myboard-v2``).

Like every store of :mod:`server.store`, this returns frozen API models, never ORM rows.
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from core.db.models import DeviceProfileRow
from search_space.devices import DEVICES, DeviceProfile, ProfileFit
from server.schemas.devices import CalibrationOut, DeviceProfileOut, Measurement


class DuplicateDevice(Exception):
    """The team already has a profile of that name, or the name is a built-in's (a 409)."""


@dataclass(frozen=True, slots=True)
class ResolvedDevice:
    """The profile a search names, and its row when it is the team's own (``None``: a built-in)."""

    profile: DeviceProfile
    row_id: int | None


class DeviceStore:
    """The built-in device profiles and the teams' own, on the SQL store of ``session_factory``."""

    def __init__(self, session_factory: sessionmaker[Session]) -> None:
        self.session_factory = session_factory

    def list_devices(self, team_id: int) -> list[DeviceProfileOut]:
        """The built-ins by name, then the team's own by name."""
        with self.session_factory() as session:
            rows = session.scalars(
                select(DeviceProfileRow).where(DeviceProfileRow.team_id == team_id).order_by(DeviceProfileRow.name)
            ).all()
            return [builtin_out(DEVICES[name]) for name in sorted(DEVICES)] + [profile_out(row) for row in rows]

    def get_device(self, team_id: int, name: str) -> DeviceProfileOut | None:
        """The built-in or the team's own profile named ``name`` (None: neither)."""
        if name in DEVICES:
            return builtin_out(DEVICES[name])
        with self.session_factory() as session:
            row = _team_row(session, team_id, name)
            return profile_out(row) if row is not None else None

    def resolve(self, team_id: int, name: str) -> ResolvedDevice | None:
        """What a search of the team naming ``name`` runs on (None: no such profile for this team)."""
        if name in DEVICES:
            return ResolvedDevice(DEVICES[name], None)
        with self.session_factory() as session:
            row = _team_row(session, team_id, name)
            return ResolvedDevice(row.profile(), row.id) if row is not None else None

    def create_device(self, team_id: int, profile: DeviceProfile, fit: ProfileFit | None = None,
                      measurements: list[tuple[int, float]] | None = None) -> DeviceProfileOut:
        """Record the team's new profile (with its fit and measurements when calibrated); DuplicateDevice if taken."""
        if profile.name in DEVICES:
            raise DuplicateDevice(f"{profile.name!r} is a built-in device profile; give the team's another name")
        row = DeviceProfileRow(
            team_id=team_id, name=profile.name, seconds_per_mflop=profile.seconds_per_mflop,
            intercept_s=profile.intercept_s, sram_bytes=profile.sram_bytes, flash_bytes=profile.flash_bytes,
            r_squared=fit.r_squared if fit is not None else None,
            max_abs_error_s=fit.max_abs_error_s if fit is not None else None,
            measurements=[[flops, latency_s] for flops, latency_s in measurements] if measurements else None,
        )
        taken = DuplicateDevice(f"the team already has a device profile named {profile.name!r}; profiles never "
                                "change, so give a new one another name (e.g. a version suffix)")
        try:
            with self.session_factory.begin() as session:
                if _team_row(session, team_id, profile.name) is not None:
                    raise taken
                session.add(row)
                session.flush()
                return profile_out(row)
        except IntegrityError:
            with self.session_factory() as session:
                if _team_row(session, team_id, profile.name) is not None:
                    raise taken from None  # another request created it first
            raise


def _team_row(session: Session, team_id: int, name: str) -> DeviceProfileRow | None:
    return session.scalar(
        select(DeviceProfileRow).where(DeviceProfileRow.team_id == team_id, DeviceProfileRow.name == name)
    )


def builtin_out(profile: DeviceProfile) -> DeviceProfileOut:
    return DeviceProfileOut(name=profile.name, seconds_per_mflop=profile.seconds_per_mflop,
                            intercept_s=profile.intercept_s, sram_bytes=profile.sram_bytes,
                            flash_bytes=profile.flash_bytes, builtin=True, calibration=None)


def profile_out(row: DeviceProfileRow) -> DeviceProfileOut:
    """The API view of a team's profile row, with its fit when it was calibrated."""
    calibration = None
    if row.measurements is not None and row.r_squared is not None and row.max_abs_error_s is not None:
        calibration = CalibrationOut(
            n_points=len(row.measurements), r_squared=row.r_squared, max_abs_error_s=row.max_abs_error_s,
            measurements=[Measurement.model_construct(flops=flops, latency_s=latency_s)
                          for flops, latency_s in row.measurements],
        )
    return DeviceProfileOut(name=row.name, seconds_per_mflop=row.seconds_per_mflop, intercept_s=row.intercept_s,
                            sram_bytes=row.sram_bytes, flash_bytes=row.flash_bytes, builtin=row.team_id is None,
                            calibration=calibration)
