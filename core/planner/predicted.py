"""Which of a generation's proposals train, under a search with ``predictor``: those the predictor ranks best.

Each generation the search's strategy proposes :data:`POOL_FACTOR` x λ children (λ the
search's ``children``; when it cannot find that many, the ones it found, at least λ; fewer
and it proposes λ as it would without a predictor). The predictor fitted on the team's
trained candidates of the dataset and recipe (:func:`core.predictor.predictor_for`) ranks
them:

- a threshold search by predicted mean validation accuracy, the highest first (ties: the
  strategy's order);
- a search whose strategy ranks by error, latency and arena together (pareto: nsga2) by
  :func:`search_space.pareto.selection_order` of (1 − predicted accuracy, predicted latency,
  predicted arena): the rank of the non-dominated sorting, then crowding distance.

The λ − e best train, and e = :func:`explored_count` (a quarter of λ, rounded half up: none
for λ = 1, one for 2 to 5) drawn at random among the rest of the pool, reproducibly (an RNG
seeded like the generation's mutation RNG). Every trained child records its
``predicted_accuracy``; the generation records what happened (:mod:`core.predictor.record`).
A predictor that cannot fit (:class:`core.predictor.Unfit`) or predict leaves the generation to
the strategy's own λ proposals, exactly as without a predictor, and the record says why.
The proposals not chosen are not recorded; those a constraint rejected are, as always.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from core.db.models import Run, Search
from core.planner.objectives import search_strategy
from core.predictor import BY_ACCURACY, BY_FRONT, Unfit, fallback_record, predictor_for, ranked_record
from search_space.constraints import Limits
from search_space.devices import DeviceProfile
from search_space.mutation import ChildGenerationError, Offspring
from search_space.pareto import selection_order

POOL_FACTOR = 4
"""Proposals per trained child of a generation under ``predictor``."""
EXPLORATION_SHARE = 0.25
"""The share of a generation's λ trained children drawn at random from the proposals the predictor did not rank best."""


@dataclass(frozen=True, slots=True)
class Chosen:
    """The children that train (with what the predictor expected of each) and the generation's predictor record."""

    offspring: Offspring
    predicted: tuple[float | None, ...]
    """Each child's ``predicted_accuracy`` (``None``: no predictor ranked it)."""
    record: dict[str, Any] | None
    """:attr:`core.db.models.Generation.predictor` (``None``: the search has no predictor)."""


def explored_count(children: int) -> int:
    """How many of ``children`` trained children are drawn at random: :data:`EXPLORATION_SHARE`, rounded half up."""
    return math.floor(children * EXPLORATION_SHARE + 0.5)


def picked(order: Sequence[int], children: int, rng: random.Random) -> tuple[list[int], list[int]]:
    """``(exploited, explored)``: the first of ``order`` (the pool, best first) and the draws among the rest."""
    explore = max(0, min(explored_count(children), len(order) - children))
    exploited = list(order[: children - explore])
    return exploited, rng.sample(list(order[children - explore:]), explore)


def choose_children(session: Session, search: Search, run: Run, index: int, device: DeviceProfile, limits: Limits,
                    propose: Callable[[int], Offspring]) -> Chosen:
    """Generation ``index``'s children: ``propose(n)`` is the strategy's n proposals (a fresh mutation RNG each call).

    ``ChildGenerationError`` as the strategy raises it when not even λ can be found.
    """
    children = search.children
    if not search.predictor:
        return _unranked(propose(children), None)
    predictor = predictor_for(session, search)
    if isinstance(predictor, Unfit):
        own = propose(children)
        return _unranked(own, fallback_record(predictor.reason, predictor.fitted_on, len(own.children)))
    pool = _pool(propose, children)
    try:
        predictions = predictor.predict([child.genome for child in pool.children])
    except Exception as exc:
        own = propose(children)
        reason = f"the prediction failed: {type(exc).__name__}: {exc}"
        return _unranked(own, fallback_record(reason, predictor.fitted_on, len(own.children)))
    multi_objective = search_strategy(search).multi_objective
    order = _front_order(pool, predictions, device, limits) if multi_objective else sorted(
        range(len(predictions)), key=lambda i: (-predictions[i], i))
    rng = random.Random(f"affnas/{search.seed}/{run.multiplier!r}/{index}/explore")
    exploited, explored = picked(order, children, rng)
    trained = exploited + explored
    offspring = Offspring(children=tuple(pool.children[i] for i in trained), rejected=pool.rejected,
                          attempts=pool.attempts)
    seen = [slot for slot, i in enumerate(trained) if pool.children[i].genome.canonical() in predictor.seen]
    record = ranked_record(predictor.model, predictor.fitted_on, BY_FRONT if multi_objective else BY_ACCURACY,
                           len(pool.children), len(trained), list(range(len(exploited), len(trained))), seen)
    return Chosen(offspring, tuple(predictions[i] for i in trained), record)


def _unranked(offspring: Offspring, record: dict[str, Any] | None) -> Chosen:
    return Chosen(offspring, (None,) * len(offspring.children), record)


def _pool(propose: Callable[[int], Offspring], children: int) -> Offspring:
    """:data:`POOL_FACTOR` x ``children`` proposals, or as many as the strategy found (at least ``children``)."""
    try:
        return propose(POOL_FACTOR * children)
    except ChildGenerationError as exc:
        if len(exc.children) >= children:
            return Offspring(children=exc.children, rejected=exc.rejected, attempts=exc.attempts)
    return propose(children)


def _front_order(pool: Offspring, predictions: Sequence[float], device: DeviceProfile, limits: Limits) -> list[int]:
    """The pool by :func:`~search_space.pareto.selection_order` of predicted error, latency and arena."""
    points = [(1.0 - p, device.predicted_latency_s(child.flops), float(limits.figures(child.genome, child.flops)
                                                                       .arena_bytes))
              for child, p in zip(pool.children, predictions, strict=True)]
    return selection_order(points)
