"""What every strategy is: a named object that checks a search under its thresholds and proposes its children.

:class:`Strategy` is the interface, :data:`STRATEGIES` the registry (the first registered,
``evolution``, is the default). A strategy sees a run through :class:`Proposing`, whose
:class:`RunHistory` the planner answers from the database on demand (so a strategy that needs
no history costs no query), and a search under admission through :class:`Admitting`.
"""

from __future__ import annotations

import random
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Protocol

from search_space.cost import genome_flops
from search_space.genome import Genome
from search_space.mutation import Offspring
from search_space.pareto import Objectives
from search_space.registry import Parameter, Problem, Registry
from search_space.space import SearchSpace


@dataclass(frozen=True, slots=True)
class Member:
    """A trained candidate of a run, as a strategy sees it."""

    id: int
    """Candidate id (opaque to the strategy; children name their parent by it)."""
    genome: Genome
    penalty: float
    """Lower is better."""
    order: int
    """When it was trained: a strictly increasing position in the run's history (older = smaller)."""
    generation: int = 0
    """The generation it was spawned in: NSGA-II's population takes a generation's members in together."""
    objectives: Objectives | None = None
    """Its error (the penalty), predicted latency and arena, for a strategy that ranks by all three
    (:attr:`Strategy.multi_objective`; :func:`search_space.pareto.genome_objectives`); ``None`` for the others."""


class RunHistory(Protocol):
    """What a run holds so far, asked for only by the strategies that need it."""

    def members(self) -> Sequence[Member]:
        """The run's ranked, fully trained candidates, oldest first (``order`` 0, 1, ...)."""
        ...

    def seen(self) -> AbstractSet[str]:
        """The canonical strings of every genome the run holds (trained, cached or rejected)."""
        ...


@dataclass(frozen=True, slots=True)
class Proposing:
    """One generation of one run to propose."""

    space: SearchSpace
    children: int
    flops_threshold: int
    rng: random.Random
    mutation: str
    """The search's mutation reach (:data:`search_space.reaches.REACHES`)."""
    params: Mapping[str, int]
    """The strategy's parameters, defaults filled in."""
    parent: Genome
    """The last generation's best child (before the first generation: the space's minimal genome)."""
    history: RunHistory


@dataclass(frozen=True, slots=True)
class Admitting:
    """A search under admission: can every run propose its first generation?"""

    space: SearchSpace
    start: Genome
    """The genome every run starts from (the space's minimal genome)."""
    children: int
    mutation: str
    thresholds: Sequence[tuple[float, int]]
    """Each run's Flops multiplier and threshold, in the request's order."""


class Strategy(ABC):
    """A search strategy: subclass, set the attributes, and register an instance in :data:`STRATEGIES`."""

    name: str
    title: str
    """How the dashboard names it, e.g. ``evolution (1, λ)``."""
    description: str
    """What it does, as the API documents it."""
    parameters: tuple[Parameter, ...] = ()
    inherits: bool = True
    """Whether its children have a parent whose trained weights they may start from (``inherit``)."""
    no_inherit_reason: str = ""
    """Why ``inherit`` is refused when it does not inherit."""
    one_parent: bool = False
    """Whether a generation's children all come from one parent (recorded as the generation's parent)."""
    mutates: bool = True
    """Whether its children are mutations (so the mutation reach matters)."""
    multi_objective: bool = False
    """Whether it ranks members by their :attr:`Member.objectives` (error, latency and arena together), so it
    runs only under a multi-objective objective (:mod:`search_space.objectives`), whose runs fill them in."""

    def check(self, params: Mapping[str, int]) -> None:
        """``ValueError`` when the parameters do not go together (each is within its bounds already)."""
        return None

    @abstractmethod
    def admission(self, admitting: Admitting) -> list[Problem]:
        """Why a run could not propose its first generation (empty: every run can)."""

    @abstractmethod
    def propose(self, proposing: Proposing) -> Offspring:
        """The generation's children (``ChildGenerationError`` when too few can be found)."""


STRATEGIES: Registry[Strategy] = Registry("strategy")


def smallest_fits(admitting: Admitting) -> list[Problem]:
    """The admission of a strategy that samples the space first: the smallest network fits under every threshold."""
    smallest = genome_flops(admitting.start)
    return [(("flops_multipliers", i), f"multiplier {multiplier}: no network of this search space fits under its "
             f"threshold of {threshold:,} flops (the smallest, {admitting.start.canonical()}, has {smallest:,})")
            for i, (multiplier, threshold) in enumerate(admitting.thresholds) if smallest > threshold]
