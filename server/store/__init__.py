"""The API's reads and writes, one module per resource; every public method is one transaction.

Routes and the command line call a store and get frozen snapshots (pydantic models or
dataclasses) back, never ORM rows. The stores write only teams, keys and worker tokens
themselves (:mod:`server.store.teams`, :mod:`server.store.workers`); a submitted search, and
every later change of state, is the planner's, through :mod:`core.orchestrator` (the one door).

:class:`Store` is every resource's store on one session factory, as the app, the command
line and the tests hold it; device profiles are :class:`server.store.devices.DeviceStore`'s.
"""

from __future__ import annotations

from sqlalchemy import text

from server.store.artifacts import ArtifactStore
from server.store.candidates import CandidateStore
from server.store.front import FrontStore
from server.store.measurements import MeasurementStore
from server.store.searches import SearchStore
from server.store.teams import TeamStore
from server.store.workers import WorkerStore


class Store(TeamStore, WorkerStore, SearchStore, CandidateStore, FrontStore, ArtifactStore, MeasurementStore):
    """The SQL store as the API sees it."""

    def ping(self) -> None:
        """Raise if the database cannot answer a trivial query."""
        with self.session_factory() as session:
            session.execute(text("SELECT 1"))
