"""A team's searches as the API reads them, with their runs, best candidates, progress and budget.

A submitted search is recorded through :meth:`core.orchestrator.Orchestrator.create_search`,
and every later change of state is the planner's, through the orchestrator too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

from core.db.models import BoardMeasurement, Candidate, DeviceProfileRow, FinalModel, Generation, Run, Search
from core.planner.objectives import objective_of
from core.states import BARRIER_DONE, FINISHED, RANKED, CandidateStatus, SearchStatus
from search_space.devices import DeviceProfile
from search_space.objectives import FINAL_FRONT
from server import views
from server.schemas.runs import FinalOut
from server.schemas.searches import SearchOut, SearchPage, SearchProgress, TrainingBudget
from server.store.common import SessionStore, device_names, search_select


class SearchStore(SessionStore):
    """Searches, read with their runs (they are written through :mod:`core.orchestrator`)."""

    def list_searches(self, team_id: int, limit: int, offset: int) -> SearchPage:
        """The team's searches, newest first."""
        with self.session_factory() as session:
            total = session.scalar(select(func.count()).select_from(Search).where(Search.team_id == team_id)) or 0
            rows = session.execute(
                search_select().where(Search.team_id == team_id)
                .order_by(Search.created_at.desc(), Search.id.desc()).limit(limit).offset(offset)
            ).all()
            tallies = _tallies(session, [s.id for s, _, _ in rows])
            progress = _progress(session, [s for s, _, _ in rows], tallies)
            budgets = _budgets(tallies)
            items = [views.search_summary(s, dataset, device.name, progress[s.id], budgets[s.id])
                     for s, dataset, device in rows]
            return SearchPage(items=items, total=total, limit=limit, offset=offset)

    def search_status(self, team_id: int, search_id: int) -> SearchStatus | None:
        """The status of the team's search (None when it has no such search)."""
        with self.session_factory() as session:
            return session.scalar(select(Search.status).where(Search.id == search_id, Search.team_id == team_id))

    def get_search(self, team_id: int, search_id: int) -> SearchOut | None:
        """The team's search with its runs, each with its best candidate, counts and final model."""
        with self.session_factory() as session:
            row = session.execute(
                search_select().where(Search.id == search_id, Search.team_id == team_id)
            ).first()
            if row is None:
                return None
            search, dataset, device = row
            runs = session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).all()
            tallies = _tallies(session, [search_id])
            counts = _candidate_counts(tallies.get(search_id, {}))
            finals = final_views(session, search, device)
            bests = _best_candidates(session, runs)
            names = device_names(session, list(bests.values()))
            predictor = _predictor_records(session, [run.id for run in runs]) if search.predictor else {}
            run_views = [
                views.run_out(run, device, bests.get(run.id), counts.get(run.id, _zero_counts()),
                              finals.get(run.id, []), names, predictor.get(run.id, []))
                for run in runs
            ]
            summary = views.search_summary(search, dataset, device.name,
                                           _progress(session, [search], tallies)[search.id],
                                           _budgets(tallies)[search.id])
            return SearchOut(**dict(summary), device_profile=views.device_out(device), runs=run_views)

    def search_device(self, team_id: int, search_id: int) -> DeviceProfile | None:
        """The device profile the team's search is judged on (None when it has no such search)."""
        with self.session_factory() as session:
            device = session.scalars(select(DeviceProfileRow).join(Search, Search.device_id == DeviceProfileRow.id)
                                     .where(Search.id == search_id, Search.team_id == team_id)).first()
            return device.profile() if device is not None else None


def final_views(session: Session, search: Search, device: DeviceProfileRow) -> dict[int, list[FinalOut]]:
    """Every final model of the search by run id, each run's best-ranked first (they are inserted in that order);
    a pareto search's files linked by final model (:func:`server.views.file_link`)."""
    finals = session.scalars(select(FinalModel).join(Run, FinalModel.run_id == Run.id)
                             .where(Run.search_id == search.id).order_by(FinalModel.id)).all()
    board: dict[int, list[BoardMeasurement]] = {}
    for measurement in session.scalars(select(BoardMeasurement).where(
            BoardMeasurement.search_id == search.id).order_by(BoardMeasurement.id)):
        board.setdefault(measurement.final_model_id, []).append(measurement)
    trained = {c.id: c for c in session.scalars(
        select(Candidate).where(Candidate.id.in_([f.candidate_id for f in finals])))}
    by_final = objective_of(search).multi_objective
    out: dict[int, list[FinalOut]] = {}
    for final in finals:
        out.setdefault(final.run_id, []).append(views.final_out(
            final, search.id, device, search.precision, trained[final.candidate_id], board.get(final.id, []),
            by_final=by_final))
    return out


def _predictor_records(session: Session, run_ids: Sequence[int]) -> dict[int, list[tuple[int, dict[str, Any]]]]:
    """Each run's generations' predictor records (``(index, record)``, the first generation first)."""
    records: dict[int, list[tuple[int, dict[str, Any]]]] = {}
    for run_id, index, record in session.execute(
            select(Generation.run_id, Generation.index, Generation.predictor)
            .where(Generation.run_id.in_(run_ids)).order_by(Generation.run_id, Generation.index, Generation.id)):
        if isinstance(record, dict):
            records.setdefault(run_id, []).append((index, record))
    return records


@dataclass(frozen=True, slots=True)
class Tally:
    """The candidates of one run in one status: how many, how many hold a slot, their images trained and seconds."""

    n: int
    slotted: int
    images_trained: int
    train_seconds: float


Tallies = dict[int, dict[tuple[int, CandidateStatus], Tally]]
"""By search id: a :class:`Tally` per ``(run id, status)``."""


def _tallies(session: Session, ids: Sequence[int]) -> Tallies:
    """The searches' candidates counted and summed by run and status in one pass: what a search's counts, progress
    and budget are made of. One aggregate over the ``(search_id, run_id, status)`` index, which covers it on
    PostgreSQL and holds it in its order (an index-only scan grouped as it reads, migration 0017): the three
    aggregates it replaces read a search's entries three times and hashed them."""
    tallies: Tallies = {search_id: {} for search_id in ids}
    for search_id, run_id, status, n, slotted, images, seconds in session.execute(tallies_query(ids)):
        tallies[search_id][(run_id, CandidateStatus(status))] = Tally(n, slotted, int(images), float(seconds))
    return tallies


def tallies_query(ids: Sequence[int]) -> Select[*tuple[Any, ...]]:
    """The aggregate of :func:`_tallies`, grouped in the order of the index that holds it."""
    return (select(Candidate.search_id, Candidate.run_id, Candidate.status, func.count(), func.count(Candidate.slot),
                   func.coalesce(func.sum(Candidate.images_trained), 0),
                   func.coalesce(func.sum(Candidate.train_seconds), 0.0))
            .where(Candidate.search_id.in_(ids)).group_by(Candidate.search_id, Candidate.run_id, Candidate.status))


def _zero_counts() -> dict[str, int]:
    return {status.value: 0 for status in CandidateStatus}


def _candidate_counts(tallies: dict[tuple[int, CandidateStatus], Tally]) -> dict[int, dict[str, int]]:
    """A search's candidates by run id and status (every status present, zero when none)."""
    counts: dict[int, dict[str, int]] = {}
    for (run_id, status), tally in tallies.items():
        counts.setdefault(run_id, _zero_counts())[status.value] = tally.n
    return counts


def _progress(session: Session, searches: Sequence[Search], tallies: Tallies) -> dict[int, SearchProgress]:
    """For each search: children done (trained, cached or failed) and final trainings ended, against planned."""
    ids = [s.id for s in searches]
    done = {search_id: sum(t.slotted for (_, status), t in by_key.items() if status in BARRIER_DONE)
            for search_id, by_key in tallies.items()}
    finals: dict[int, int] = {search_id: n for search_id, n in session.execute(
        select(Run.search_id, func.count()).join(FinalModel, FinalModel.run_id == Run.id)
        .where(Run.search_id.in_(ids), FinalModel.status.in_(FINISHED)).group_by(Run.search_id)
    )}
    queued: dict[int, int] = {}  # finals per run, of the runs that have queued theirs
    runs: dict[int, list[int]] = {}
    for search_id, run_id, n in session.execute(
        select(Run.search_id, Run.id, func.count(FinalModel.id)).outerjoin(FinalModel, FinalModel.run_id == Run.id)
        .where(Run.search_id.in_(ids)).group_by(Run.search_id, Run.id)
    ):
        runs.setdefault(search_id, []).append(run_id)
        queued[run_id] = n
    progress = {}
    for s in searches:
        per_run = 0 if s.simulated else planned_finals(s)  # a simulated search plans no final training
        search_runs = runs.get(s.id, [])
        progress[s.id] = SearchProgress(
            children_done=done.get(s.id, 0), children_planned=len(search_runs) * s.generations * s.children,
            finals_done=finals.get(s.id, 0), finals_planned=sum(queued[r] or per_run for r in search_runs))
    return progress


def planned_finals(search: Search) -> int:
    """The final trainings one run of ``search`` plans before it queues them: one (threshold), ``final_front``
    (pareto; fewer when its front is smaller)."""
    params = search.strategy_params or {}
    return int(params.get(FINAL_FRONT.name, 1)) if FINAL_FRONT in objective_of(search).parameters else 1


def _budgets(tallies: Tallies) -> dict[int, TrainingBudget]:
    """For each search: the children a worker trained to a result, their images × epochs and training seconds."""
    budgets = {}
    for search_id, by_key in tallies.items():
        trained = [t for (_, status), t in by_key.items() if status == CandidateStatus.SUCCEEDED]
        budgets[search_id] = TrainingBudget(children_trained=sum(t.n for t in trained),
                                            images_trained=sum(t.images_trained for t in trained),
                                            train_seconds=sum((t.train_seconds for t in trained), 0.0))
    return budgets


def _best_candidates(session: Session, runs: Sequence[Run]) -> dict[int, Candidate]:
    """Each run's best: ``runs.best_candidate_id`` once the planner set it (one query for all), else the
    lowest penalty (then id) with a result that stands for the whole recipe (fully trained: neither a halving
    rung's nor a pruned child's)."""
    chosen = [run.best_candidate_id for run in runs if run.best_candidate_id is not None]
    found = {c.run_id: c for c in session.scalars(select(Candidate).where(Candidate.id.in_(chosen)))} if chosen else {}
    for run in runs:
        if run.best_candidate_id is None:
            best = session.scalar(
                select(Candidate)
                .where(Candidate.run_id == run.id, Candidate.status.in_(RANKED), Candidate.penalty.is_not(None),
                       Candidate.fully_trained.is_(True))
                .order_by(Candidate.penalty, Candidate.id).limit(1)
            )
            if best is not None:
                found[run.id] = best
    return found
