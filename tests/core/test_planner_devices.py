"""The device profile rows a search records (core.planner), on PostgreSQL and SQLite.

A built-in's snapshot is written once and never changed; a team's own profile is used only
by that team's searches; every candidate records the profile and threshold that judged it.
"""

from __future__ import annotations

import random

import pytest
from sqlalchemy import func, select, update

from core import planner
from core.catalog import BUILTIN
from core.db.models import Candidate, DeviceProfileRow, Run
from core.orchestrator import in_transaction
from search_space.devices import STM32F746G_DISCO, DeviceProfile
from server.schemas.searches import SearchRequest
from server.store import Store
from server.store.devices import DeviceStore
from tests.support.planning import SMALL_SEARCH, make_search

BOARD = DeviceProfile("myboard", seconds_per_mflop=0.02, intercept_s=0.05, sram_bytes=512 * 1024,
                      flash_bytes=4 * 1024 * 1024)


def _team(store: Store) -> int:
    team, _ = store.create_team(f"devices-{random.randrange(1 << 30)}")
    return team.id


def _search_on(store: Store, team_id: int, device: DeviceProfile, device_id: int | None) -> int:
    request = SearchRequest(**{**SMALL_SEARCH, "device": device.name})
    return store.create_search(team_id, request, BUILTIN["synthetic"], device, request.resolved_space(),
                               device_id=device_id)


def test_the_builtin_is_snapshotted_once_for_every_team(store: Store) -> None:
    make_search(store)
    make_search(store)
    with store.session_factory() as s:
        [row] = s.scalars(select(DeviceProfileRow)).all()
        assert (row.team_id, row.profile()) == (None, STM32F746G_DISCO)


def test_a_builtin_snapshot_is_never_changed_under_its_searches(store: Store) -> None:
    make_search(store)
    with store.session_factory.begin() as s:  # as if an older release had snapshotted other numbers
        s.execute(update(DeviceProfileRow).values(seconds_per_mflop=0.06))
    with pytest.raises(RuntimeError, match="a changed board needs a new name"):
        make_search(store)
    with store.session_factory() as s:
        assert s.scalar(select(DeviceProfileRow.seconds_per_mflop)) == 0.06


def test_a_search_on_a_teams_profile_uses_its_row(store: Store) -> None:
    team_id = _team(store)
    DeviceStore(store.session_factory).create_device(team_id, BOARD)
    resolved = DeviceStore(store.session_factory).resolve(team_id, "myboard")
    assert resolved is not None and resolved.profile == BOARD
    sid = _search_on(store, team_id, resolved.profile, resolved.row_id)
    in_transaction(store.session_factory, lambda s: planner.start_search(s, sid))
    with store.session_factory() as s:
        thresholds = dict(s.execute(select(Run.id, Run.flops_threshold).where(Run.search_id == sid)).all())
        candidates = s.scalars(select(Candidate).where(Candidate.search_id == sid)).all()
        assert candidates
        for c in candidates:
            assert (c.device_profile_id, c.flops_threshold) == (resolved.row_id, thresholds[c.run_id])
            assert c.predicted_latency_s == BOARD.predicted_latency_s(c.flops)
        assert s.scalar(select(func.count()).select_from(DeviceProfileRow)) == 1  # no built-in snapshot needed


def test_another_teams_profile_row_is_refused(store: Store) -> None:
    owner = _team(store)
    DeviceStore(store.session_factory).create_device(owner, BOARD)
    resolved = DeviceStore(store.session_factory).resolve(owner, "myboard")
    assert resolved is not None and DeviceStore(store.session_factory).resolve(_team(store), "myboard") is None
    with pytest.raises(ValueError, match="is not team"):
        _search_on(store, _team(store), resolved.profile, resolved.row_id)
