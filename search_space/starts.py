"""Where a run's search starts: the first parent (evolution) or first population (aging, nsga2) it grows from.

A search names one :class:`Start` of :data:`STARTS` (the first, ``minimal``, is the default;
see :mod:`search_space.registry`):

- ``minimal``: the paper's, the smallest network of the space
  (:func:`search_space.space.minimal_parent`), whatever the run's threshold;
- ``sampled``: the first parent, or population, drawn among the feasible networks near the run's
  threshold, so a run with a large budget does not spend its first generations growing.

Independently of it, a search with ``warm_start`` starts from the team's best trained candidates
on the same dataset instead, where it has any that meet the run's constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

from search_space.registry import Registry


@dataclass(frozen=True, slots=True)
class Start:
    name: str
    description: str
    """What it is, as the API documents it."""


STARTS: Registry[Start] = Registry("start")
MINIMAL = STARTS.register(Start(
    "minimal", "the paper's: the first parent is the smallest network of the space")).name
SAMPLED = STARTS.register(Start(
    "sampled", "the first parent, or population, is drawn among feasible networks near the run's threshold")).name
