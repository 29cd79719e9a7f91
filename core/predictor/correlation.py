"""How well the predictor ranked: Kendall's τ of what it expected against what the networks reached, from the store.

Over the candidates a predictor ranked (``predicted_accuracy`` recorded before they trained)
that then trained in full (``succeeded`` and fully trained: a cached child reuses an earlier
result, which the predictor may have been fitted on). ``unseen`` (the default) leaves out the
children whose network the predictor had been fitted on (their generation's record lists their
slots, ``seen_slots``), so τ measures forecasts only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Candidate, Generation, Search
from core.states import CandidateStatus


@dataclass(frozen=True, slots=True)
class RankCorrelation:
    """Kendall's τ-b of predicted against reached mean validation accuracy, on ``n`` candidates."""

    tau: float | None
    """``None`` on fewer than two candidates or when either side does not vary."""
    p_value: float | None
    n: int


def predicted_and_reached(session: Session, *, search_id: int | None = None, team_id: int | None = None,
                          unseen: bool = True) -> list[tuple[float, float]]:
    """``(predicted_accuracy, val_acc_mean)`` of the search's (or the team's) ranked, freshly trained candidates."""
    if (search_id is None) == (team_id is None):
        raise ValueError("search_id or team_id: give exactly one")
    query = (select(Candidate.predicted_accuracy, Candidate.val_acc_mean, Candidate.slot, Generation.predictor)
             .join(Generation, Candidate.generation_id == Generation.id)
             .where(Candidate.predicted_accuracy.is_not(None), Candidate.val_acc_mean.is_not(None),
                    Candidate.status == CandidateStatus.SUCCEEDED, Candidate.fully_trained.is_(True)))
    if search_id is not None:
        query = query.where(Candidate.search_id == search_id)
    else:
        query = query.join(Search, Candidate.search_id == Search.id).where(Search.team_id == team_id)
    pairs = []
    for predicted, reached, slot, record in session.execute(query.order_by(Candidate.id)):
        if unseen and isinstance(record, dict) and slot in (record.get("seen_slots") or []):
            continue
        pairs.append((float(predicted), float(reached)))
    return pairs


def predictor_rank_correlation(session: Session, *, search_id: int | None = None, team_id: int | None = None,
                               unseen: bool = True) -> RankCorrelation:
    """Kendall's τ of the predictor over a search's candidates (``search_id``) or a team's (``team_id``)."""
    from scipy.stats import kendalltau

    pairs = predicted_and_reached(session, search_id=search_id, team_id=team_id, unseen=unseen)
    if len(pairs) < 2 or len({p for p, _ in pairs}) < 2 or len({r for _, r in pairs}) < 2:
        return RankCorrelation(None, None, len(pairs))
    result = kendalltau([p for p, _ in pairs], [r for _, r in pairs])
    tau, p_value = float(result.statistic), float(result.pvalue)
    return RankCorrelation(tau if math.isfinite(tau) else None, p_value if math.isfinite(p_value) else None,
                           len(pairs))
