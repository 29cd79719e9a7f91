"""Every registry of the search's concepts together: what a search request names and sets.

A search names one objective, one strategy, one mutation reach, one fidelity, one deployment
precision and a list of constraints; the strategies', the fidelities' and the objectives'
parameters are request fields of their own (:func:`parameters`). A strategy is one of
:data:`STRATEGIES` or the strategy an objective evolves by without a choice (``nsga2``,
``pareto``'s), :func:`strategies` lists them all; :func:`strategy_of` is the one a search
runs (its objective's, :meth:`~search_space.objectives.Objective.strategy_for`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from search_space.constraints import CONSTRAINTS
from search_space.fidelity import FIDELITIES
from search_space.objectives import OBJECTIVES, Objective
from search_space.precisions import PRECISIONS
from search_space.reaches import REACHES
from search_space.registry import Parameter
from search_space.starts import STARTS
from search_space.strategies import STRATEGIES, Strategy


@dataclass(frozen=True, slots=True)
class OwnedParameter:
    """A parameter and who owns it: ``("strategy", "aging")``, ``("fidelity", "halving")``, ``("objective",
    "pareto")`` (its own ``final_front``, and the parameters of the strategy it evolves by)."""

    concept: str
    owner: str
    parameter: Parameter


def own_strategy(objective: Objective) -> Strategy | None:
    """The strategy ``objective`` evolves by that no request chooses (pareto's nsga2); ``None``: the request's."""
    strategy = objective.strategy_for(None)
    return None if strategy.name in STRATEGIES else strategy


def choosing_objectives() -> tuple[str, ...]:
    """The objectives under which a request chooses its strategy (``threshold``): ``strategy`` is theirs."""
    return tuple(o.name for o in OBJECTIVES if own_strategy(o) is None)


class StrategyChoices:
    """Every strategy a search may run, by name: :data:`STRATEGIES` (the first the default), then each objective's
    own (:func:`own_strategy`), asked for when used so that a strategy registered later is among them.

    It answers as a :class:`~search_space.registry.Registry` is read (names, ``in``, iteration, ``get``)."""

    concept = STRATEGIES.concept

    def _items(self) -> dict[str, Strategy]:
        items = {s.name: s for s in STRATEGIES}
        for objective in OBJECTIVES:
            strategy = own_strategy(objective)
            if strategy is not None:
                items.setdefault(strategy.name, strategy)
        return items

    def names(self) -> tuple[str, ...]:
        return tuple(self._items())

    @property
    def default(self) -> str:
        return STRATEGIES.default

    def get(self, name: str) -> Strategy:
        try:
            return self._items()[name]
        except KeyError:
            raise ValueError(f"{self.concept}: must be one of {', '.join(self._items())} (got {name!r})") from None

    def __contains__(self, name: object) -> bool:
        return name in self._items()

    def __iter__(self) -> Iterator[Strategy]:
        return iter(tuple(self._items().values()))


ALL_STRATEGIES = StrategyChoices()


def objective_of(name: str) -> Objective:
    """The objective named ``name`` (``ValueError`` listing the registered ones)."""
    return OBJECTIVES.get(name)


def strategy_of(objective: str, strategy: str | None) -> Strategy:
    """The strategy a search of ``objective`` runs, given its ``strategy`` (``None``: left out); ``ValueError``
    starting ``strategy:`` when they do not go together (:meth:`~search_space.objectives.Objective.strategy_for`)."""
    return OBJECTIVES.get(objective).strategy_for(strategy)


def parameters() -> list[OwnedParameter]:
    """Every registered strategy's, fidelity's and objective's parameters, in registration order (an objective's
    own strategy's parameters are the objective's)."""
    owned = [OwnedParameter("strategy", s.name, p) for s in STRATEGIES for p in s.parameters]
    owned += [OwnedParameter("fidelity", f.name, p) for f in FIDELITIES for p in f.parameters]
    for objective in OBJECTIVES:
        strategy = own_strategy(objective)
        own = (*(strategy.parameters if strategy is not None else ()), *objective.parameters)
        owned += [OwnedParameter("objective", objective.name, p) for p in own]
    return owned


__all__ = ["ALL_STRATEGIES", "CONSTRAINTS", "FIDELITIES", "OBJECTIVES", "PRECISIONS", "REACHES", "STARTS", "STRATEGIES",
           "OwnedParameter", "StrategyChoices", "choosing_objectives", "objective_of", "own_strategy", "parameters",
           "strategy_of"]
