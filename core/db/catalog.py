"""The tables of who searches and on what: ``teams``, ``api_keys``, ``worker_tokens``, ``datasets`` and
``device_profiles``.

Re-exported by :mod:`core.db.models`, the schema's one import.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import BigInteger, Float, ForeignKey, Index, Integer, String, Text, UniqueConstraint, text
from sqlalchemy.orm import Mapped, mapped_column

from core.datasets.catalog import DatasetSpec
from core.db.base import Base
from core.db.types import utcnow
from search_space.devices import DeviceProfile


class Team(Base):
    __tablename__ = "teams"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class ApiKey(Base):
    """A team's bearer key: only ``key_hash`` (sha256 hex of the key) is stored."""

    __tablename__ = "api_keys"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"), index=True)
    key_hash: Mapped[str] = mapped_column(String(64), unique=True)
    key_prefix: Mapped[str] = mapped_column(String(16), index=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(default=None)


class WorkerToken(Base):
    """A worker's bearer token (``affnas worker-token create``): it may fetch datasets by snapshot, nothing else.

    Only ``token_hash`` (sha256 hex of the token) is stored, and ``token_prefix`` to name it.
    It belongs to no team: workers train every team's searches.
    """

    __tablename__ = "worker_tokens"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    token_prefix: Mapped[str] = mapped_column(String(32), index=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(default=None)


class Dataset(Base):
    """A snapshot of the catalog entry a search named (upserted on submission)."""

    __tablename__ = "datasets"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    kind: Mapped[str] = mapped_column(String(32))
    path: Mapped[str | None] = mapped_column(Text, default=None)
    options: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    def spec(self) -> DatasetSpec:
        """The catalog entry as it was when a search named it."""
        return DatasetSpec.from_dict({"name": self.name, "kind": self.kind, "path": self.path, "options": self.options})


class DeviceProfileRow(Base):
    """A board's Flops → latency model and memories (``search_space.devices.DeviceProfile``), never updated.

    ``team_id`` NULL: the snapshot of a built-in profile (``search_space.devices.DEVICES``),
    written when a search first names it; one row per built-in name. Otherwise a team's own
    profile, given or calibrated through ``/devices``; its name is unique within the team.
    A calibrated profile keeps its fit: R², the worst absolute error and the measured
    ``[flops, latency_s]`` pairs.
    """

    __tablename__ = "device_profiles"
    __table_args__ = (
        UniqueConstraint("team_id", "name"),
        Index("uq_device_profiles_builtin_name", "name", unique=True,
              postgresql_where=text("team_id IS NULL"), sqlite_where=text("team_id IS NULL")),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    team_id: Mapped[int | None] = mapped_column(ForeignKey("teams.id"), default=None)
    name: Mapped[str] = mapped_column(String(64))
    seconds_per_mflop: Mapped[float] = mapped_column(Float)
    intercept_s: Mapped[float] = mapped_column(Float)
    sram_bytes: Mapped[int] = mapped_column(BigInteger)
    flash_bytes: Mapped[int] = mapped_column(BigInteger)
    r_squared: Mapped[float | None] = mapped_column(Float, default=None)
    max_abs_error_s: Mapped[float | None] = mapped_column(Float, default=None)
    measurements: Mapped[list[Any] | None] = mapped_column(default=None)
    """The ``[flops, latency_s]`` pairs a calibrated profile was fitted to (NULL: given, not fitted)."""

    def profile(self) -> DeviceProfile:
        return DeviceProfile(name=self.name, seconds_per_mflop=self.seconds_per_mflop, intercept_s=self.intercept_s,
                             sram_bytes=self.sram_bytes, flash_bytes=self.flash_bytes)
