"""Every registry of the search's concepts together: what a search request names and sets.

A search names one strategy, one mutation reach, one fidelity, one deployment precision and a
list of constraints; the strategies' and the fidelities' parameters are request fields of
their own (:func:`parameters`). The objectives (:data:`OBJECTIVES`) and their parameters
(``final_front`` of ``pareto``) are not among them yet: the request does not take an
objective until the planner runs one (issue 22).
"""

from __future__ import annotations

from dataclasses import dataclass

from search_space.constraints import CONSTRAINTS
from search_space.fidelity import FIDELITIES
from search_space.objectives import OBJECTIVES
from search_space.precisions import PRECISIONS
from search_space.reaches import REACHES
from search_space.registry import Parameter
from search_space.strategies import STRATEGIES


@dataclass(frozen=True, slots=True)
class OwnedParameter:
    """A parameter and who owns it: ``("strategy", "aging")``, ``("fidelity", "halving")``."""

    concept: str
    owner: str
    parameter: Parameter


def parameters() -> list[OwnedParameter]:
    """Every registered strategy's and fidelity's parameters, in registration order."""
    owned = [OwnedParameter("strategy", s.name, p) for s in STRATEGIES for p in s.parameters]
    owned += [OwnedParameter("fidelity", f.name, p) for f in FIDELITIES for p in f.parameters]
    return owned


__all__ = ["CONSTRAINTS", "FIDELITIES", "OBJECTIVES", "PRECISIONS", "REACHES", "STRATEGIES", "OwnedParameter",
           "parameters"]
