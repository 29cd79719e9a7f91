"""``nsga2``: NSGA-II (Deb et al., *A fast and elitist multiobjective genetic algorithm: NSGA-II*, 2002), the
pareto objective's strategy: one population evolved towards the whole error–latency–arena front.

The population P_t is replayed from the run's history (:func:`nsga2_population`): each
generation's fully trained members join the survivors of the one before, and NSGA-II's
elitist selection (:func:`search_space.pareto.survivor_selection`: whole fronts by Pareto
rank, the last cut by crowding distance) keeps ``population`` of them. Each child is one
mutation, with the search's reach, of the winner of a binary tournament on rank then
crowding (:func:`nsga2_children`); there is no crossover, as the paper's evolution has none.
Until a run has ``population`` trained members its generations are its initial population, as
``aging``'s are (:func:`~search_space.strategies.starting.initial_generation`). Members need
:attr:`~search_space.strategies.base.Member.objectives`.

It lives here, one module per strategy, because it does what every strategy does (propose a
generation from the run's members, under the rejection loop of
:func:`search_space.mutation.collect_children`); what a pareto search does differently from a
threshold search besides proposing (its runs, its rungs, its finalists) is
:mod:`search_space.objectives`'s. It is not registered in :data:`~search_space.strategies.STRATEGIES`:
the pareto objective names it (:meth:`search_space.objectives.Objective.strategy_for`), and a
threshold search cannot ask for it.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet

from search_space.constraints import Limits
from search_space.mutation import MutationReach, Offspring, collect_children
from search_space.pareto import Point, binary_tournament, standings, survivor_selection
from search_space.reaches import STEP
from search_space.registry import Problem
from search_space.space import SearchSpace
from search_space.strategies.aging import POPULATION
from search_space.strategies.base import Admitting, Member, Proposing, Strategy, smallest_fits, winners_mutated
from search_space.strategies.starting import initial_generation

NSGA2_ATTEMPTS_PER_CHILD = 50
"""Default mutations per child of :func:`nsga2_children`, as :func:`~search_space.mutation.spawn_children`."""


def _point(member: Member) -> Point:
    if member.objectives is None:
        raise ValueError(f"member {member.id}: has no objectives (NSGA-II ranks by error, latency and arena)")
    return member.objectives.point


def _youngest_first(members: Sequence[Member]) -> list[Member]:
    """Ties of rank and crowding go to the younger member (the higher ``order``), as aging's do."""
    return sorted(members, key=lambda m: -m.order)


def nsga2_population(history: Sequence[Member], size: int) -> list[Member]:
    """NSGA-II's population after the run's last generation, oldest first by ``order``.

    Generations are taken in ascending order; each one's members join the population, and
    while the pool is larger than ``size`` only its :func:`~search_space.pareto.survivor_selection`
    stays. ``ValueError`` when ``size`` is below 1, two members share an ``order`` or a member
    lacks objectives.
    """
    if size < 1:
        raise ValueError(f"size: must be at least 1 (got {size})")
    ordered = sorted(history, key=lambda m: m.order)
    for older, newer in itertools.pairwise(ordered):
        if older.order == newer.order:
            raise ValueError(f"history: members {older.id} and {newer.id} share order {older.order}")
    population: list[Member] = []
    for _, joining in itertools.groupby(sorted(ordered, key=lambda m: m.generation), key=lambda m: m.generation):
        pool = _youngest_first([*population, *joining])
        if len(pool) > size:
            pool = [pool[i] for i in survivor_selection([_point(m) for m in pool], size)]
        population = sorted(pool, key=lambda m: m.order)
    return population


def nsga2_children(
    population: Sequence[Member],
    space: SearchSpace,
    n_children: int,
    limits: Limits,
    rng: random.Random,
    mutation: MutationReach = STEP,
    seen: AbstractSet[str] = frozenset(),
    max_attempts: int | None = None,
) -> Offspring:
    """NSGA-II's children: each a mutation of a fresh binary tournament's winner among ``population``.

    The tournament draws two distinct members uniformly; the lower Pareto rank wins, then the
    larger crowding distance, then the younger. Each child and rejected genome names its
    parent in ``parent_id``; genomes that break a constraint of ``limits`` and duplicates are handled as in
    :func:`~search_space.strategies.aging_children`. After ``max_attempts`` attempts (default
    ``NSGA2_ATTEMPTS_PER_CHILD * n_children``), ``ChildGenerationError``.
    """
    if not population:
        raise ValueError("population: must hold at least one member")
    members = _youngest_first(population)
    standing = standings([_point(m) for m in members])
    propose = winners_mutated(lambda: members[binary_tournament(standing, rng)], space, mutation, rng)
    limit = max_attempts if max_attempts is not None else NSGA2_ATTEMPTS_PER_CHILD * n_children
    tries = f"mutations of binary tournament winners (population {len(population)})"
    return collect_children(propose, n_children, limits, limit, tries, seen)


class Nsga2(Strategy):
    name = "nsga2"
    title = "NSGA-II"
    description = ("NSGA-II: mutations of binary tournament winners on Pareto rank and crowding over error, latency "
                   "and arena; the population kept by non-dominated sorting")
    parameters = (POPULATION,)
    multi_objective = True

    def start_size(self, params: Mapping[str, int]) -> int:
        """The initial population: ``population`` members."""
        return params["population"]

    def admission(self, admitting: Admitting) -> list[Problem]:
        """The first generations sample the space: some network of it fits under the run's threshold and within
        every memory constraint."""
        return smallest_fits(admitting)

    def propose(self, proposing: Proposing) -> Offspring:
        """The initial population (:func:`~search_space.strategies.starting.initial_generation`) until the run has
        ``population`` trained members, then NSGA-II's children."""
        p = proposing
        population = nsga2_population(p.history.members(), p.params["population"])
        if len(population) < p.params["population"]:  # the initial population: the run's start
            return initial_generation(p)
        return nsga2_children(population, p.space, p.children, p.limits, p.rng, mutation=p.mutation,
                              seen=p.history.seen())


NSGA2 = Nsga2()
"""The pareto objective's strategy (not in :data:`~search_space.strategies.STRATEGIES`; see the module docstring)."""
