"""What every strategy is: a named object that checks a search under its thresholds and proposes its children.

:class:`Strategy` is the interface, :data:`STRATEGIES` the registry (the first registered,
``evolution``, is the default). A strategy sees a run through :class:`Proposing`, whose
:class:`RunHistory` the planner answers from the database on demand (so a strategy that needs
no history costs no query), and a search under admission through :class:`Admitting`.
"""

from __future__ import annotations

import dataclasses
import random
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Protocol

from search_space.constraints import CONSTRAINTS, LATENCY, Limits
from search_space.cost import genome_flops
from search_space.genome import Genome
from search_space.mutation import MutationReach, Offspring, Proposal, _check_reach, _Mutator
from search_space.pareto import Objectives
from search_space.registry import Parameter, Problem, Registry
from search_space.space import SearchSpace, minimal_parent
from search_space.starts import MINIMAL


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
    limits: Limits
    """What its children must meet: the run's Flops threshold, the device's memories, the search's precision and
    constraints (pass it to :func:`~search_space.mutation.collect_children`)."""
    rng: random.Random
    mutation: str
    """The search's mutation reach (:data:`search_space.reaches.REACHES`)."""
    params: Mapping[str, int]
    """The strategy's parameters, defaults filled in."""
    parent: Genome
    """The last generation's best child (before the first generation: the run's start, by default the space's
    minimal genome; :mod:`core.planner.starts`)."""
    history: RunHistory
    start: str = MINIMAL
    """The search's start (:data:`search_space.starts.STARTS`): where a population strategy's initial generations
    draw from (:func:`~search_space.strategies.starting.initial_generation`)."""
    initial: Sequence[Member] = ()
    """A warm start's members, best first (the team's trained candidates the run started from): a population
    strategy's initial generations take them as children first. Empty without a warm start."""


@dataclass(frozen=True, slots=True)
class Admitting:
    """A search under admission: can every run propose its first generation?"""

    space: SearchSpace
    start: Genome
    """The genome every run starts from (the space's minimal genome; under ``start: sampled``,
    :func:`~search_space.strategies.starting.start_admission` passes each evolution run's sampled parent)."""
    children: int
    mutation: str
    runs: Sequence[tuple[float, Limits]]
    """Each run's Flops multiplier and limits (its threshold and the search's memory constraints), in the
    request's order."""

    @property
    def thresholds(self) -> list[tuple[float, int]]:
        """Each run's Flops multiplier and threshold, in the request's order."""
        return [(multiplier, limits.flops_threshold) for multiplier, limits in self.runs]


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
    has_start: bool = True
    """Whether a run grows from a start (a first parent or population) that ``start: sampled`` and ``warm_start``
    may choose."""
    no_start_reason: str = ""
    """Why ``start: sampled`` and ``warm_start`` are refused when it has no start."""

    def start_size(self, params: Mapping[str, int]) -> int:
        """How many networks a run starts from: its first parent (1, the default) or its initial population."""
        return 1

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
    """The admission of a strategy that samples the space first: the smallest network fits under every threshold
    (the start genome, the fewest Flops) and within every memory constraint (:func:`memory_problems`)."""
    smallest = genome_flops(admitting.start)
    problems: list[Problem] = [
        (("flops_multipliers", i), f"multiplier {multiplier}: no network of this search space fits under its "
         f"threshold of {threshold:,} flops (the smallest, {admitting.start.canonical()}, has {smallest:,})")
        for i, (multiplier, threshold) in enumerate(admitting.thresholds) if smallest > threshold]
    return problems + memory_problems(admitting)


def smallest_networks(space: SearchSpace) -> list[Genome]:
    """The networks of ``space`` that need the least memory, one per activation: the start genome's blocks all
    stride 2 (the smallest activations, no residual ADD) with the smallest kernel (the fewest weights)."""
    start = minimal_parent(space)
    kernel = space.kernel_size.low
    return [start.replace(blocks=tuple(dataclasses.replace(b, stride=2, kernel_size=kernel, activation=activation)
                                       for b in start.blocks))
            for activation in space.activations]


def memory_problems(admitting: Admitting) -> list[Problem]:
    """Why no network of the space can meet the search's memory constraints: even the smallest does not
    (``constraints: sram: the smallest network of this search space needs a 49,477-byte fp32 arena, over the
    device's 32,768 bytes``). The memories are the same for every run, so this is judged once."""
    if not admitting.runs:
        return []
    limits = admitting.runs[0][1]
    problems: list[Problem] = []
    smallest = [limits.figures(g) for g in smallest_networks(admitting.space)]
    for name in limits.constraints:
        if name == LATENCY:
            continue
        constraint = CONSTRAINTS.get(name)
        value, limit = min(constraint.measure(f) for f in smallest), constraint.limit(limits)
        if value > limit:
            problems.append((("constraints",), f"{name}: the smallest network of this search space "
                             f"{constraint.shortfall(value, limit, limits.precision)}"))
    return problems


def winners_mutated(pick: Callable[[], Member], space: SearchSpace, mutation: MutationReach,
                    rng: random.Random) -> Callable[[], Proposal]:
    """Proposals that each mutate the member ``pick`` chooses (a tournament's winner) with ``mutation``'s reach,
    naming it as the parent; the mutations possible from a member are worked out once, however often it wins."""
    _check_reach(mutation)
    mutators: dict[Genome, _Mutator] = {}

    def propose() -> Proposal:
        parent = pick()
        mutator = mutators.get(parent.genome)
        if mutator is None:
            mutator = mutators[parent.genome] = _Mutator(parent.genome, space, mutation)
        m = mutator.draw(rng)
        return Proposal(m.child, m.action, parent.id)

    return propose
