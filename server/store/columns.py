"""A search's candidates as columns for plotting: every one, or for a huge search a sample that keeps what the charts
single out.

The dashboard's scatter and best-so-far lines are drawn from ``GET /searches/{id}/columns``. Up to
:data:`MAX_COLUMN_POINTS` candidates it holds every candidate of the search. Past that (a search of
100,000 candidates answered 28 MB in about 2 s, most of it turning 100,000 rows into Python
objects) it holds, in id order:

- an even sample by id: every k-th candidate, k = ⌈candidates / :data:`MAX_COLUMN_POINTS`⌉;
- every trained candidate on the accuracy–latency Pareto front the scatter draws (the succeeded ones with an
  accuracy no other beats with a lower or equal predicted latency, as ``charts.js``'s ``paretoFront``);
- each run's most accurate ranked (succeeded or cached) candidate of each generation, which is what the
  best-so-far lines plot;

so the front and the best-so-far lines are those of the whole search, and the clouds of points a
sample of it; ``total`` says how many candidates the search has. The selection is made in the
database (window functions, on PostgreSQL and SQLite alike): only the points sent are read into Python.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import Select, func, literal, or_, select, union
from sqlalchemy.orm import Session

from core.db.models import Candidate
from core.states import RANKED, CandidateStatus
from server.schemas.candidates import MAX_COLUMN_POINTS, CandidateColumns

FIELDS = (Candidate.id, Candidate.run_id, Candidate.generation, Candidate.status, Candidate.flops,
          Candidate.predicted_latency_s, Candidate.val_acc_mean, Candidate.penalty, Candidate.fits_device,
          Candidate.canonical)


def candidate_columns(session: Session, search_id: int, max_points: int = MAX_COLUMN_POINTS) -> CandidateColumns:
    """The search's candidates as columns: all of them up to ``max_points``, else the sample of the module."""
    total = session.scalar(select(func.count()).select_from(Candidate).where(Candidate.search_id == search_id)) or 0
    rows = session.execute(columns_query(search_id, total, max_points)).all()
    ids, runs, generations, statuses, flops, latencies, accuracies, penalties, fits, canonicals = (
        [list(column) for column in zip(*rows, strict=True)] if rows else [[] for _ in range(10)])
    return CandidateColumns.model_construct(
        id=ids, run=runs, generation=generations, status=statuses, flops=flops, predicted_latency_s=latencies,
        val_accuracy_mean=accuracies, penalty=penalties, fits_device=fits, canonical=canonicals, total=total)


def columns_query(search_id: int, total: int, max_points: int = MAX_COLUMN_POINTS) -> Select[*tuple[Any, ...]]:
    """The query of the search's columns, it having ``total`` candidates: all of them, or past ``max_points`` the
    sample."""
    query = select(*FIELDS).where(Candidate.search_id == search_id)
    if total > max_points:
        query = query.where(Candidate.id.in_(_sample_ids(search_id, -(-total // max_points))))
    return query.order_by(Candidate.id)


def _sample_ids(search_id: int, every: int) -> Any:
    """The ids of the search's candidates the sample keeps (a subquery): every ``every``-th by id, the trained ones
    on the front, each run's most accurate ranked one of each generation. Three window queries over the
    ``(search_id, id)`` index, which carries what they read on PostgreSQL (migration 0017)."""
    accuracy, latency = Candidate.val_acc_mean, Candidate.predicted_latency_s
    mine = Candidate.search_id == search_id
    by_id = select(Candidate.id, func.row_number().over(order_by=Candidate.id).label("n")).where(mine).subquery()
    # the best accuracy among the trained candidates before this one in the front's order (latency, then accuracy)
    below = func.max(accuracy).over(order_by=(latency, accuracy.desc(), Candidate.id), rows=(None, -1))
    trained = select(Candidate.id, accuracy.label("accuracy"), below.label("below")).where(
        mine, Candidate.status == CandidateStatus.SUCCEEDED, accuracy.is_not(None)).subquery()
    in_generation = func.row_number().over(partition_by=(Candidate.run_id, Candidate.generation),
                                           order_by=(accuracy.desc(), Candidate.id))
    ranked = select(Candidate.id, in_generation.label("place")).where(
        mine, Candidate.status.in_(RANKED), accuracy.is_not(None)).subquery()
    return union(
        select(by_id.c.id).where((by_id.c.n - 1) % literal(every) == 0),
        select(trained.c.id).where(or_(trained.c.below.is_(None), trained.c.accuracy > trained.c.below)),
        select(ranked.c.id).where(ranked.c.place == 1),
    )
