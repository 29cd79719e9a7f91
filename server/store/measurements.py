"""A search's board measurements, as the API reads them."""

from __future__ import annotations

from sqlalchemy import select

from core.db.models import BoardMeasurement
from server import views
from server.schemas.measurements import BoardMeasurementOut
from server.store.common import SessionStore, owns


class MeasurementStore(SessionStore):
    """Board measurements of a team's searches."""

    def board_measurements(self, team_id: int, search_id: int) -> list[BoardMeasurementOut] | None:
        """Every board measurement of the team's search, oldest first (None when it has no such search)."""
        with self.session_factory() as session:
            if not owns(session, team_id, search_id):
                return None
            rows = session.scalars(select(BoardMeasurement).where(BoardMeasurement.search_id == search_id)
                                   .order_by(BoardMeasurement.id))
            return [views.board_measurement_out(row) for row in rows]
