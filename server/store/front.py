"""A pareto search's front as the API reads it: its run's non-dominated trained candidates and hypervolume."""

from __future__ import annotations

from sqlalchemy import select

from core.db.models import Run, Search
from core.planner.objectives import objective_of, trained_candidates
from server import views
from server.schemas.front import FrontOut
from server.store.common import SessionStore, device_names, search_select
from server.store.searches import final_views


class NoFront(Exception):
    """The search optimises no front (its objective is not multi-objective): the message says so."""


class FrontStore(SessionStore):
    """The fronts of a team's pareto searches."""

    def front(self, team_id: int, search_id: int) -> FrontOut | None:
        """The front of the team's search (None when it has no such search; :class:`NoFront` for a search whose
        objective has none, threshold)."""
        with self.session_factory() as session:
            row = session.execute(search_select().where(Search.id == search_id, Search.team_id == team_id)).first()
            if row is None:
                return None
            search, _, device = row
            objective = objective_of(search)
            if not objective.multi_objective:
                raise NoFront(f"search {search_id} has no front: its objective is {objective.name} ({objective.title}; "
                              "submit it with objective pareto for one)")
            run = session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).first()
            if run is None:
                raise NoFront(f"search {search_id} has no run")
            trained = trained_candidates(session, run.id)
            finals = {final.candidate: final for final in final_views(session, search, device).get(run.id, [])}
            return views.front_out(search, run, device, trained, finals, device_names(session, trained))
