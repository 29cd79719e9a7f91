"""Search constraints: what a child must satisfy to be trained, judged before training (pure, no I/O).

A search names a list of :class:`Constraint` of :data:`CONSTRAINTS` (default
:data:`DEFAULT_CONSTRAINTS`, all of them):

- ``latency`` (required: a run *is* its Flops threshold): the child's Flops are at most its
  run's threshold, the paper's eq. 4 (``["latency"]`` alone is exactly the paper's search);
- ``sram``: the TensorFlow Lite Micro arena predicted at the search's precision
  (:func:`search_space.arena.predicted_arena_bytes`) fits the device's SRAM;
- ``flash``: the ``.tflite`` file predicted at the search's precision fits the device's flash.

A child that breaks one is recorded ``rejected`` with the constraint and both figures, never
trained. A search's constraints are kept in registration order (:func:`in_order`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from search_space.registry import Registry, spoken


@dataclass(frozen=True, slots=True)
class Constraint:
    name: str
    description: str
    """What a child must satisfy, as the API documents it."""
    required: bool = False
    """Whether every search has it."""


CONSTRAINTS: Registry[Constraint] = Registry("constraint")
LATENCY = CONSTRAINTS.register(Constraint(
    "latency", "Flops at most the run's threshold (the paper's eq. 4; required)", required=True)).name
SRAM = CONSTRAINTS.register(Constraint(
    "sram", "the TensorFlow Lite Micro arena predicted at the search's precision fits the device's SRAM")).name
FLASH = CONSTRAINTS.register(Constraint(
    "flash", "the .tflite file predicted at the search's precision fits the device's flash")).name

DEFAULT_CONSTRAINTS: tuple[str, ...] = CONSTRAINTS.names()
"""Every constraint: a child is trained only if it meets its latency budget and runs on the board."""


def constraints_problem(names: Sequence[str]) -> str | None:
    """Why ``names`` is not a search's constraints (``None``: it is): each registered, none twice, the required in."""
    if not names:
        return "at least one constraint"
    for name in names:
        CONSTRAINTS.get(name)  # ValueError listing the registered names
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        return f"duplicate constraints: {spoken(duplicates, quote=True, last='and')}"
    missing = [c.name for c in CONSTRAINTS if c.required and c.name not in names]
    if missing:
        return f"must include {spoken(missing, quote=True, last='and')} (every run is its Flops threshold)"
    return None


def in_order(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` in registration order (the order they are checked in): a search's constraints as recorded."""
    return tuple(c.name for c in CONSTRAINTS if c.name in names)
