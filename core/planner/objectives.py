"""A search's objective as the planner and the API apply it to rows: its strategy, and a run's trained candidates as
the contenders it ranks, promotes and finally trains (:mod:`search_space.objectives`, pure).

A contender's objectives are :func:`search_space.pareto.genome_objectives` of its candidate: its
penalty (at its rung under halving), the predicted latency of its genome on the search's device
and its predicted TFLM arena at the search's precision (as its row recorded them). A threshold
search ranks by the penalty alone (ties: the lower slot, then id), as it always has.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Candidate, Search
from core.states import RANKED
from search_space.arena import ArenaPrecision
from search_space.concepts import strategy_of
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.objectives import OBJECTIVES, Contender, Objective
from search_space.pareto import Objectives, genome_objectives
from search_space.strategies import Strategy

_NO_SLOT = 1 << 30


def objective_of(search: Search) -> Objective:
    """The search's objective (:data:`search_space.objectives.OBJECTIVES`)."""
    return OBJECTIVES.get(search.objective)


def search_strategy(search: Search) -> Strategy:
    """The strategy the search's runs propose children by: its recorded one, as its objective accepts it."""
    return strategy_of(search.objective, search.strategy)


def candidate_objectives(candidate: Candidate, device: DeviceProfile, precision: str) -> Objectives:
    """A trained candidate's error (its penalty), predicted latency on ``device`` and arena at ``precision``.

    The latency and arena are those its row recorded when it was spawned (on its search's device, at its
    precision: the very figures :func:`~search_space.pareto.genome_objectives` works out); a row recorded before
    migration 0011 has no arena, and is worked out.
    """
    penalty = float(candidate.penalty) if candidate.penalty is not None else float("nan")
    if candidate.predicted_arena_bytes is not None:
        return Objectives(penalty, candidate.predicted_latency_s, candidate.predicted_arena_bytes)
    return genome_objectives(penalty, Genome.from_dict(candidate.genome), device, cast(ArenaPrecision, precision))


def contender(candidate: Candidate, device: DeviceProfile, precision: str) -> Contender:
    """``candidate`` as its objective ranks it (ties: its slot, then id)."""
    return Contender(candidate.id, candidate_objectives(candidate, device, precision),
                     candidate.slot if candidate.slot is not None else _NO_SLOT)


def trained_candidates(session: Session, run_id: int) -> list[Candidate]:
    """The run's ranked, fully trained candidates (succeeded or cached, with a penalty), oldest first."""
    return list(session.scalars(
        select(Candidate).where(Candidate.run_id == run_id, Candidate.status.in_(RANKED),
                                Candidate.penalty.is_not(None), Candidate.fully_trained.is_(True))
        .order_by(Candidate.generation, Candidate.slot, Candidate.id)
    ))


def contenders(candidates: Sequence[Candidate], device: DeviceProfile, precision: str) -> list[Contender]:
    return [contender(c, device, precision) for c in candidates]
