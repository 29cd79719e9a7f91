"""Learning-curve pruning of a ``prune`` search's children: the planner's half of :mod:`search_space.pruning`.

A training child's heartbeat after an epoch carries its accuracy curve so far
(:class:`core.jobs.EpochProgress`). :func:`prune_decision` reads the rest from the store (its
generation's best fully trained sibling, the fully trained curves of its search) and asks the
rule; the heartbeat's answer (:class:`core.jobs.Liveness`) carries the reason back. The worker
then stops after that epoch and reports the result of the epochs it trained (scored at its best
epoch so far), marked with the reason; :func:`pruned_columns` records it: still ``succeeded``, but
not ``fully_trained``, so it is never a parent, a best, a cache source or a front member, and it
counts as done for its generation. Under a multi-objective search (pareto) the best a child is
held to is that of the siblings no slower and no larger in arena than it: a cheaper network is
worth its lower accuracy on the front. Only full-fidelity children are pruned (the API refuses
``prune`` with ``halving``, which already stops children early).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from core.db.models import Candidate, Search
from core.jobs import EpochProgress, Job, JobKind
from core.planner.objectives import objective_of
from core.recipe import Recipe
from core.results import EvaluationResult
from core.states import RANKED, CandidateStatus
from search_space.fidelity import FIDELITIES
from search_space.pruning import Curve, min_epochs, prune_reason

REFERENCE_CURVES = 200
"""The most recent fully trained curves of a search the rule compares a child with (bounds a heartbeat's reads)."""


def prune_decision(session: Session, job: Job, progress: EpochProgress) -> str | None:
    """Why the child of ``job`` should stop after the epoch ``progress`` reports (``None``: it goes on).

    Nothing unless its search has ``prune`` at full fidelity; the rule's cheap conditions (the epochs
    trained) are checked before the store is read for the best and the reference curves.
    """
    if job.kind is not JobKind.TRAIN or not progress.val_accuracy:
        return None
    candidate = session.get(Candidate, job.target_id)
    if candidate is None or candidate.slot is None:
        return None
    search = session.get_one(Search, candidate.search_id)
    if not search.prune or FIDELITIES.get(search.fidelity).in_rungs:
        return None
    epochs = Recipe.model_validate(search.recipe).epochs
    if not min_epochs(epochs) <= len(progress.val_accuracy) < epochs:
        return None
    best = generation_best(session, search, candidate)
    if best is None:
        return None
    return prune_reason(progress.val_accuracy, epochs, best, reference_curves(session, search.id))


def generation_best(session: Session, search: Search, candidate: Candidate) -> float | None:
    """The highest mean validation accuracy among ``candidate``'s fully trained siblings (``None``: none yet);
    under a multi-objective search, among those no slower and no larger in arena than it."""
    where = [Candidate.generation_id == candidate.generation_id, Candidate.slot.is_not(None),
             Candidate.id != candidate.id, Candidate.status.in_(RANKED), Candidate.fully_trained.is_(True),
             Candidate.val_acc_mean.is_not(None)]
    if objective_of(search).multi_objective:
        where.append(Candidate.predicted_latency_s <= candidate.predicted_latency_s)
        if candidate.predicted_arena_bytes is not None:
            where.append(Candidate.predicted_arena_bytes <= candidate.predicted_arena_bytes)
    best = session.scalar(select(func.max(Candidate.val_acc_mean)).where(*where))
    return None if best is None else float(best)


def reference_curves(session: Session, search_id: int) -> list[Curve]:
    """The accuracy curves of the search's children trained in full (the latest :data:`REFERENCE_CURVES`)."""
    histories = session.scalars(
        select(Candidate.history)
        .where(Candidate.search_id == search_id, Candidate.status == CandidateStatus.SUCCEEDED,
               Candidate.fully_trained.is_(True))
        .order_by(Candidate.id.desc()).limit(REFERENCE_CURVES)
    ).all()
    return [[record.get("val_accuracy_mean") for record in history] for history in histories if history]


def pruned_columns(outcome: EvaluationResult) -> dict[str, Any]:
    """The candidate columns of a result whose training was pruned (none for one that was not)."""
    if outcome.prune_reason is None:
        return {}
    return {"prune_reason": outcome.prune_reason, "fully_trained": False}
