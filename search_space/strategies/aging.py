"""``aging``: regularized ("aging") evolution, Real et al., *Regularized evolution for image classifier
architecture search* (AAAI 2019), as µNAS and NNI use it.

The population P is the most recent trained members (:func:`aging_population`: the oldest
is removed as new ones arrive, however good it was); each child is a mutation of the winner
of a tournament among S members drawn from it (:func:`tournament`, :func:`aging_children`).
Until a run has P trained members its generations are its initial population
(:func:`~search_space.strategies.starting.initial_generation`: by default samples of the space, as
``random`` draws them; near the threshold under ``start: sampled``; the team's best under ``warm_start``).

A tournament's ties go to the younger member (the higher ``order``), in the spirit of
aging. A NaN penalty loses to every number.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet

from search_space.constraints import Limits
from search_space.mutation import MutationReach, Offspring, collect_children
from search_space.reaches import STEP
from search_space.registry import Parameter, Problem
from search_space.space import SearchSpace
from search_space.strategies.base import (
    STRATEGIES,
    Admitting,
    Member,
    Proposing,
    Strategy,
    smallest_fits,
    winners_mutated,
)
from search_space.strategies.starting import initial_generation

AGING_ATTEMPTS_PER_CHILD = 50
"""Default mutations per child of :func:`aging_children`, as :func:`~search_space.mutation.spawn_children`."""

MAX_POPULATION = 10_000
AGING_POPULATION_PER_CHILD = 4
"""An aging search's default population: this many children per generation (its first generations sample it)."""
POPULATION = Parameter(
    "population", f"aging, and objective pareto (nsga2): the population P (default {AGING_POPULATION_PER_CHILD} × "
    "children)",
    2, MAX_POPULATION, lambda children, params: max(2, AGING_POPULATION_PER_CHILD * children))
"""The population P, a request field: aging's, and the one the pareto objective's NSGA-II shares (one field, one
set of bounds and default)."""


def aging_population(history: Sequence[Member], size: int) -> list[Member]:
    """Regularized evolution's population: the ``size`` most recent members by ``order``, oldest first.

    Everything older is removed, however good. ``ValueError`` when ``size`` is below 1 or
    two members share an ``order``.
    """
    if size < 1:
        raise ValueError(f"size: must be at least 1 (got {size})")
    ordered = sorted(history, key=lambda m: m.order)
    for older, newer in itertools.pairwise(ordered):
        if older.order == newer.order:
            raise ValueError(f"history: members {older.id} and {newer.id} share order {older.order}")
    return ordered[-size:]


def _rank(member: Member) -> tuple[float, int]:
    """Tournament key, smallest wins: the lowest penalty (NaN last), then the youngest."""
    penalty = math.inf if math.isnan(member.penalty) else member.penalty
    return (penalty, -member.order)


def tournament(population: Sequence[Member], sample_size: int, rng: random.Random) -> Member:
    """The best of ``sample_size`` distinct members drawn uniformly from ``population``.

    Best is the lowest penalty; ties go to the younger member (higher ``order``). When
    ``sample_size`` covers the population every member takes part and ``rng`` is not used.
    """
    if not population:
        raise ValueError("population: must hold at least one member")
    if sample_size < 1:
        raise ValueError(f"sample_size: must be at least 1 (got {sample_size})")
    sample = population if sample_size >= len(population) else rng.sample(list(population), sample_size)
    return min(sample, key=_rank)


def aging_children(
    population: Sequence[Member],
    sample_size: int,
    space: SearchSpace,
    n_children: int,
    limits: Limits,
    rng: random.Random,
    mutation: MutationReach = STEP,
    seen: AbstractSet[str] = frozenset(),
    max_attempts: int | None = None,
) -> Offspring:
    """Regularized evolution's children: each a mutation of a fresh tournament's winner.

    Every attempt runs :func:`tournament` over ``population`` with ``sample_size``, then
    one :func:`~search_space.mutation.mutate` of the winner's genome with ``mutation``'s
    reach; each child and rejected genome names its parent in ``parent_id`` and the change
    in ``action`` (``blocks[2].filters 16->24``). Genomes that break a constraint of ``limits`` and duplicates are
    handled as in :func:`~search_space.strategies.random_children` (a child equal to a
    population member is only avoided when it is in ``seen``). After ``max_attempts``
    attempts (default ``AGING_ATTEMPTS_PER_CHILD * n_children``), ``ChildGenerationError``.
    A member outside ``space`` is a ``ValueError``, when it first wins a tournament.
    """
    if not population:
        raise ValueError("population: must hold at least one member")
    if sample_size < 1:
        raise ValueError(f"sample_size: must be at least 1 (got {sample_size})")
    propose = winners_mutated(lambda: tournament(population, sample_size, rng), space, mutation, rng)
    limit = max_attempts if max_attempts is not None else AGING_ATTEMPTS_PER_CHILD * n_children
    tries = f"mutations of tournament winners (population {len(population)}, sample {sample_size})"
    return collect_children(propose, n_children, limits, limit, tries, seen)


class Aging(Strategy):
    name = "aging"
    title = "aging (regularized evolution)"
    description = ("regularized evolution: a tournament of sample_size among the population most recent "
                   "children, the oldest removed")
    parameters = (
        POPULATION,
        Parameter("sample_size", "aging only: the tournament sample S, at most population (default population / 4, "
                  "at least 2)", 1, MAX_POPULATION, lambda children, params: max(2, params["population"] // 4),
                  label="tournament"),
    )

    def check(self, params: Mapping[str, int]) -> None:
        if params["sample_size"] > params["population"]:
            raise ValueError(f"sample_size: at most population ({params['population']}), got {params['sample_size']}")

    def start_size(self, params: Mapping[str, int]) -> int:
        """The initial population: ``population`` members."""
        return params["population"]

    def admission(self, admitting: Admitting) -> list[Problem]:
        """The first generations sample the space: some network of it fits under each threshold."""
        return smallest_fits(admitting)

    def propose(self, proposing: Proposing) -> Offspring:
        """The initial population (:func:`~search_space.strategies.starting.initial_generation`) until the run has
        ``population`` trained children, then mutations of tournament winners."""
        p = proposing
        population = aging_population(p.history.members(), p.params["population"])
        if len(population) < p.params["population"]:  # the initial population: the run's start
            return initial_generation(p)
        return aging_children(population, p.params["sample_size"], p.space, p.children, p.limits, p.rng,
                              mutation=p.mutation, seen=p.history.seen())


AGING = STRATEGIES.register(Aging()).name
