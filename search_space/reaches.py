"""Mutation reaches: how far one move of :func:`search_space.mutation.mutate` takes a numeric value.

A :class:`Reach` owns its name, its description and its outcomes: the values a range's
value may move to, and the input sizes an input side may move to. Registered in
:data:`REACHES` (the first, ``step``, is the default; see :mod:`search_space.registry`):

- ``step`` (the paper's operator): ±1 natural step;
- ``resample``: every *other* value its range admits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from search_space.registry import Registry
from search_space.space import IntRange, SearchSpace


@dataclass(frozen=True, slots=True)
class Reach:
    name: str
    description: str
    """What it does, as the API documents it."""
    values: Callable[[int, IntRange], list[int]]
    """The values ``value`` may move to inside a range."""
    input_sizes: Callable[[int, SearchSpace], list[int]]
    """The input sizes an input side may move to."""


def _steps(value: int, r: IntRange) -> list[int]:
    """Values one natural step away inside ``r``; a single unit when the step overshoots both ways."""
    moves = [v for v in (value - r.step, value + r.step) if v in r]
    if not moves:
        moves = [v for v in (value - 1, value + 1) if v in r]
    return moves


def _input_steps(value: int, space: SearchSpace) -> list[int]:
    allowed = set(space.input_sizes())
    moves = [v for v in (value - space.input_size.step, value + space.input_size.step) if v in allowed]
    if not moves:
        sizes = sorted(allowed - {value}, key=lambda s: abs(s - value))
        moves = sizes[:1]
    return moves


def _others(value: int, r: IntRange) -> list[int]:
    """Every value of ``r`` but ``value``, ascending (the ``resample`` outcomes)."""
    return [v for v in range(r.low, r.high + 1) if v != value]


def _input_others(value: int, space: SearchSpace) -> list[int]:
    return [s for s in space.input_sizes() if s != value]


REACHES: Registry[Reach] = Registry("mutation")
STEP = REACHES.register(Reach("step", "one step, e.g. ±4 filters", _steps, _input_steps)).name
RESAMPLE = REACHES.register(Reach("resample", "the changed value drawn uniformly from its whole range",
                                  _others, _input_others)).name
