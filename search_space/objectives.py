"""What a search optimises: the validation error under each latency budget, or the whole front at once (pure).

Each is an :class:`Objective` registered in :data:`OBJECTIVES` (:mod:`search_space.registry`; the
first, ``threshold``, is the default). It owns the decisions that differ between them, as pure
functions the planner calls:

- :meth:`Objective.runs`: how a search's runs are laid out from its Flops multipliers;
- :meth:`Objective.strategy_for`: which strategy proposes the children;
- :meth:`Objective.ranked`: how trained candidates are ordered for selection;
- :meth:`Objective.promoted`: who goes on to the next rung under ``fidelity: halving``;
- :meth:`Objective.finalists`: which candidates of a run get a final training.

``threshold`` is the paper's search, as affnas has always run it: one run per multiplier,
each under its own Flops threshold, the lowest penalty winning everywhere (ties: the lower
slot, then the lower id) and its best child the one final model.

``pareto`` is one run over the device under an upper latency bound, the largest multiplier's
threshold, that evolves one population by NSGA-II (:mod:`search_space.strategies.nsga2`) over
three objectives, :class:`~search_space.pareto.Objectives`: validation error, predicted latency
and predicted arena at the search's precision. Candidates are ordered by Pareto rank, then
crowding distance (descending), then slot and id; a rung promotes the first ``1/eta`` of that
order (multi-objective successive halving: the rung's error, the genome's latency and arena);
the final trainings are ``final_front`` members of the run's non-dominated front spread along
latency (:func:`~search_space.pareto.front_spread`). Its hypervolume is taken in
:meth:`ObjectiveSpace.for_run <search_space.pareto.ObjectiveSpace.for_run>` of the run's threshold.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from search_space.devices import flops_threshold
from search_space.fidelity import RungResult, promoted, survivors
from search_space.pareto import Objectives, front_spread, non_dominated, selection_order
from search_space.registry import Parameter, Registry
from search_space.strategies import NSGA2, STRATEGIES, Strategy

DEFAULT_FINAL_FRONT = 5
MAX_FINAL_FRONT = 20
"""At most this many final trainings (one each) for one pareto search."""


@dataclass(frozen=True, slots=True)
class RunPlan:
    """One run of a search: its multiplier, its Flops threshold and where its multiplier is in the request."""

    multiplier: float
    flops_threshold: int
    position: int
    """The index of ``multiplier`` in the request's ``flops_multipliers`` (where a problem of the run is reported)."""


@dataclass(frozen=True, slots=True)
class Contender:
    """A trained candidate competing to be selected, promoted or finally trained; ties: the lower slot, then id."""

    id: int
    objectives: Objectives
    """Its error (the penalty, at its rung under halving), predicted latency and arena."""
    slot: int = 0


def _tie_order(contenders: Sequence[Contender]) -> list[Contender]:
    return sorted(contenders, key=lambda c: (c.slot, c.id))


class Objective(ABC):
    """What a search optimises: subclass, set the attributes, and register an instance in :data:`OBJECTIVES`."""

    name: str
    title: str
    """How the dashboard names it."""
    description: str
    """What it does, as the API documents it."""
    parameters: tuple[Parameter, ...] = ()
    multi_objective: bool = False
    """Whether it ranks by error, latency and arena together (so its members need objectives, and its strategy
    must be :attr:`~search_space.strategies.base.Strategy.multi_objective`)."""

    @abstractmethod
    def runs(self, multipliers: Sequence[float], base_flops: int) -> tuple[RunPlan, ...]:
        """The runs of a search with these Flops multipliers (``ValueError`` as :func:`flops_threshold` raises)."""

    @abstractmethod
    def strategy_for(self, requested: str | None) -> Strategy:
        """The strategy that proposes the children, given the request's ``strategy`` (``None``: left out).

        ``ValueError`` starting ``strategy:`` when the requested one does not go with this objective.
        """

    @abstractmethod
    def ranked(self, contenders: Sequence[Contender]) -> list[int]:
        """The contenders' ids, the best first (a generation's selected child is the first)."""

    def promoted(self, contenders: Sequence[Contender], started: int, eta: int) -> list[int]:
        """The ids that go on to the next rung: the first :func:`~search_space.fidelity.survivors` of :meth:`ranked`.

        ``started`` counts the children that began the rung (failed ones included).
        """
        return self.ranked(contenders)[: survivors(started, eta)]

    @abstractmethod
    def finalists(self, contenders: Sequence[Contender], params: Mapping[str, int]) -> list[int]:
        """The ids of a run's candidates that get a final training, of all its fully trained ones."""


OBJECTIVES: Registry[Objective] = Registry("objective")


class Threshold(Objective):
    name = "threshold"
    title = "error under each threshold"
    description = "one run per Flops multiplier, each under its threshold; the lowest penalty wins (the paper's)"

    def runs(self, multipliers: Sequence[float], base_flops: int) -> tuple[RunPlan, ...]:
        return tuple(RunPlan(m, flops_threshold(m, base_flops), i) for i, m in enumerate(multipliers))

    def strategy_for(self, requested: str | None) -> Strategy:
        strategy = STRATEGIES.get(requested if requested is not None else STRATEGIES.default)
        if strategy.multi_objective:
            fronts = [o.name for o in OBJECTIVES if o.multi_objective]
            raise ValueError(f"strategy: {strategy.name} ranks by error, latency and arena together; it runs under "
                             f"objective {', '.join(fronts)}")
        return strategy

    def ranked(self, contenders: Sequence[Contender]) -> list[int]:
        return [c.id for c in sorted(contenders, key=lambda c: (c.objectives.error, c.slot, c.id))]

    def promoted(self, contenders: Sequence[Contender], started: int, eta: int) -> list[int]:
        """:func:`search_space.fidelity.promoted` on the contenders' errors: the lowest penalties go on."""
        return promoted([RungResult(c.id, c.objectives.error, c.slot) for c in contenders], started, eta)

    def finalists(self, contenders: Sequence[Contender], params: Mapping[str, int]) -> list[int]:
        """The one lowest penalty, A* (ties: the lower id, the first trained, as a run's best is kept)."""
        return [min(contenders, key=lambda c: (c.objectives.error, c.id)).id] if contenders else []


FINAL_FRONT = Parameter(
    "final_front", f"pareto only: how many members of the front get a final training, spread along latency "
    f"(default {DEFAULT_FINAL_FRONT})", 1, MAX_FINAL_FRONT, lambda children, params: DEFAULT_FINAL_FRONT)


class Pareto(Objective):
    name = "pareto"
    title = "error–latency–arena front"
    description = ("one run under the largest multiplier's threshold that evolves a population by NSGA-II over "
                   "validation error, predicted latency and predicted arena; its result is the front")
    parameters = (FINAL_FRONT,)
    multi_objective = True
    strategy = NSGA2

    def runs(self, multipliers: Sequence[float], base_flops: int) -> tuple[RunPlan, ...]:
        """One run, under the largest multiplier's threshold (the first of equal ones)."""
        if not multipliers:
            raise ValueError("flops_multipliers: at least one multiplier is needed")
        position = max(range(len(multipliers)), key=lambda i: (multipliers[i], -i))
        largest = multipliers[position]
        return (RunPlan(largest, flops_threshold(largest, base_flops), position),)

    def strategy_for(self, requested: str | None) -> Strategy:
        if requested is not None and requested != self.strategy.name:
            raise ValueError(f"strategy: objective {self.name} evolves its population by {self.strategy.title} "
                             f"(strategy {self.strategy.name}); got {requested!r}")
        return self.strategy

    def ranked(self, contenders: Sequence[Contender]) -> list[int]:
        """Pareto rank, then crowding distance (descending), then slot and id."""
        ordered = _tie_order(contenders)
        return [ordered[i].id for i in selection_order([c.objectives.point for c in ordered])]

    def finalists(self, contenders: Sequence[Contender], params: Mapping[str, int]) -> list[int]:
        """``final_front`` members of the non-dominated front spread along latency, fastest first."""
        ordered = _tie_order(contenders)
        front = [ordered[i] for i in non_dominated([c.objectives.point for c in ordered])]
        return [front[i].id for i in front_spread([c.objectives.point for c in front], params["final_front"])]


THRESHOLD = OBJECTIVES.register(Threshold()).name
PARETO = OBJECTIVES.register(Pareto()).name
