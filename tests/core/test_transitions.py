"""The transition table (core.transitions.LIFECYCLES) and the one conditional transition function, on real
PostgreSQL and SQLite: a move happens only from an allowed source, and the caller is told whether it did."""

from __future__ import annotations

import pytest
from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.db.models import Candidate, Run, Search
from core.orchestrator import in_transaction
from core.states import (
    ACTIVE,
    CandidateStatus,
    FinalStatus,
    GenerationStatus,
    MeasurementStatus,
    RunStatus,
    SearchStatus,
)
from core.transitions import LIFECYCLES, transition
from server.store import Store
from tests.support.planning import make_search


@pytest.fixture
def factory(store: Store) -> sessionmaker[Session]:
    return store.session_factory


def _status(factory: sessionmaker[Session], model: type[Search] | type[Candidate], row_id: int) -> str:
    with factory() as session:
        return session.scalars(select(model.status).where(model.id == row_id)).one()


# -- the table ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("table", "to", "sources"), [
    ("searches", SearchStatus.RUNNING, {SearchStatus.QUEUED}),
    ("searches", SearchStatus.SUCCEEDED, {SearchStatus.RUNNING}),
    ("searches", SearchStatus.CANCELLED, set(ACTIVE)),
    ("runs", RunStatus.FAILED, set(ACTIVE)),
    ("final_models", FinalStatus.QUEUED, {FinalStatus.RUNNING}),
    ("final_models", FinalStatus.CANCELLED, {FinalStatus.QUEUED}),
    ("candidates", CandidateStatus.QUEUED, {CandidateStatus.RUNNING, CandidateStatus.SUCCEEDED}),
    ("candidates", CandidateStatus.FAILED, {CandidateStatus.QUEUED, CandidateStatus.RUNNING}),
    ("generations", GenerationStatus.CLOSED, {GenerationStatus.OPEN}),
    ("board_measurements", MeasurementStatus.FAILED, {MeasurementStatus.RUNNING}),
])
def test_the_table_says_where_each_state_is_reached_from(table, to, sources):
    assert LIFECYCLES[table].sources_of(to) == sources


@pytest.mark.parametrize(("table", "to"), [
    ("searches", SearchStatus.QUEUED),  # a search is only created queued
    ("candidates", CandidateStatus.REJECTED),  # rejected and cached are written when the child is created
    ("candidates", CandidateStatus.CACHED),
    ("generations", GenerationStatus.OPEN),
    ("board_measurements", MeasurementStatus.QUEUED),  # a measurement is never retried
])
def test_a_state_no_transition_leads_to_is_refused(table, to):
    with pytest.raises(ValueError, match="no transition leads to"):
        LIFECYCLES[table].sources_of(to)


def test_finished_searches_runs_and_finals_never_move_again():
    for table in ("searches", "runs", "final_models"):
        lifecycle = LIFECYCLES[table]
        assert all(not set(froms) & {SearchStatus.SUCCEEDED, SearchStatus.FAILED, SearchStatus.CANCELLED}
                   for froms in lifecycle.sources.values()), table


# -- the function -------------------------------------------------------------------------------
def test_a_row_moves_once_and_the_session_sees_it(factory: sessionmaker[Session]) -> None:
    search_id = make_search(Store(factory))
    with factory.begin() as session:
        search = session.get_one(Search, search_id)
        assert transition(session, search, SearchStatus.RUNNING, status_reason="test") is True
        assert (search.status, search.status_reason) == (SearchStatus.RUNNING, "test")
        assert transition(session, search, SearchStatus.RUNNING) is False  # running is not a source of running
    assert _status(factory, Search, search_id) == SearchStatus.RUNNING


def test_a_stale_row_does_not_move_from_a_state_it_has_left(factory: sessionmaker[Session]) -> None:
    """The condition is the database's state, not the session's: a row another writer moved on stays put."""
    search_id = make_search(Store(factory))
    with factory.begin() as session:
        search = session.get_one(Search, search_id)
        assert search.status == SearchStatus.QUEUED
        session.execute(update(Search).where(Search.id == search_id).values(status=SearchStatus.CANCELLED)
                        .execution_options(synchronize_session=False))  # another writer, behind the session's back
        assert search.status == SearchStatus.QUEUED  # what the session still believes
        assert transition(session, search, SearchStatus.RUNNING) is False
    assert _status(factory, Search, search_id) == SearchStatus.CANCELLED


def test_rows_selected_by_a_condition_move_from_the_given_sources_only(factory: sessionmaker[Session]) -> None:
    search_id = make_search(Store(factory))
    with factory.begin() as session:
        first, second = session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).all()
        assert transition(session, first, RunStatus.RUNNING)
    moved = in_transaction(factory, lambda s: transition(
        s, Run, RunStatus.CANCELLED, Run.search_id == search_id, sources=[RunStatus.QUEUED]))
    assert moved is True
    with factory() as session:
        assert dict(session.execute(select(Run.id, Run.status).where(Run.search_id == search_id)).all()) == {
            first.id: RunStatus.RUNNING, second.id: RunStatus.CANCELLED}
    assert in_transaction(factory, lambda s: transition(
        s, Run, RunStatus.CANCELLED, Run.search_id == search_id, sources=[RunStatus.QUEUED])) is False


def test_a_move_the_table_forbids_is_refused_before_any_sql(factory: sessionmaker[Session]) -> None:
    search_id = make_search(Store(factory))
    with factory.begin() as session:
        search = session.get_one(Search, search_id)
        with pytest.raises(ValueError, match="may not move"):
            transition(session, search, SearchStatus.SUCCEEDED, sources=[SearchStatus.QUEUED])
        with pytest.raises(ValueError, match="no transition leads to"):
            transition(session, search, SearchStatus.QUEUED)
    assert _status(factory, Search, search_id) == SearchStatus.QUEUED


def test_a_halving_child_goes_back_to_queued_only_from_succeeded_or_running(factory: sessionmaker[Session]) -> None:
    search_id = make_search(Store(factory))
    in_transaction(factory, lambda s: planner.start_search(s, search_id))
    with factory() as session:
        child = session.scalars(select(Candidate.id).where(Candidate.search_id == search_id,
                                                           Candidate.status == CandidateStatus.QUEUED)).first()
    assert child is not None

    def move(to: CandidateStatus) -> bool:
        return in_transaction(factory, lambda s: transition(s, Candidate, to, Candidate.id == child))

    assert move(CandidateStatus.QUEUED) is False  # queued is not a source of queued
    assert move(CandidateStatus.SUCCEEDED) is False  # a child is claimed before it succeeds
    assert move(CandidateStatus.RUNNING) is True
    assert move(CandidateStatus.SUCCEEDED) is True
    assert move(CandidateStatus.RUNNING) is False
    assert move(CandidateStatus.QUEUED) is True  # promoted to the next rung
    assert _status(factory, Candidate, child) == CandidateStatus.QUEUED
