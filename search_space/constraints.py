"""Search constraints: what a child must satisfy to be trained, judged before training (pure, no I/O).

A search names a list of :class:`Constraint` of :data:`CONSTRAINTS` (default
:data:`DEFAULT_CONSTRAINTS`, all of them):

- ``latency`` (required: a run *is* its Flops threshold): the child's Flops are at most its
  run's threshold, the paper's eq. 4 (``["latency"]`` alone is exactly the paper's search);
- ``sram``: the TensorFlow Lite Micro arena predicted at the search's precision
  (:func:`search_space.arena.predicted_arena_bytes`) fits the device's SRAM;
- ``flash``: the ``.tflite`` file predicted at the search's precision fits the device's flash.

A child that breaks one is recorded ``rejected`` with the constraint and both figures
(:attr:`Violation.reason`: ``sram: 1,108,480 > 327,680 bytes (fp32 arena)``), never trained.
A search's constraints are kept, and checked, in registration order (:func:`in_order`), so the
cheap Flops count goes first and a genome over its threshold never costs an arena prediction.

:class:`Limits` is what one run's children are judged by (its threshold, the device's memories,
the search's precision and constraints): every strategy gets it, and the rejection loop
(:func:`search_space.mutation.collect_children`) asks it for a child's first
:meth:`~Limits.violation`. :class:`Figures` works each figure out once, when first asked for.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

from search_space.arena import ArenaPrecision, predicted_arena_bytes
from search_space.cost import genome_flops
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.precisions import PRECISIONS
from search_space.registry import Registry, spoken
from search_space.resolve import ResolvedNetwork, resolve
from search_space.tflite_size import predicted_tflite_bytes

REJECTED_OVER_THRESHOLD = "flops_over_threshold"
"""How the ``latency`` constraint's rejection reason begins (as every rejection before memory constraints)."""


class Figures:
    """A genome's figures that constraints judge, at one precision, each worked out once when first asked for."""

    __slots__ = ("_arena", "_flops", "_net", "_tflite", "genome", "precision")

    def __init__(self, genome: Genome, precision: str, flops: int | None = None) -> None:
        self.genome = genome
        self.precision = precision
        self._flops = flops
        self._net: ResolvedNetwork | None = None
        self._arena: int | None = None
        self._tflite: int | None = None

    @property
    def flops(self) -> int:
        if self._flops is None:
            self._flops = genome_flops(self.genome)
        return self._flops

    def _resolved(self) -> ResolvedNetwork:
        if self._net is None:
            self._net = resolve(self.genome)
        return self._net

    @property
    def arena_bytes(self) -> int:
        """TFLM's arena predicted at the precision (:func:`search_space.arena.predicted_arena_bytes`)."""
        if self._arena is None:
            self._arena = predicted_arena_bytes(self._resolved(), cast(ArenaPrecision, self.precision))
        return self._arena

    @property
    def tflite_bytes(self) -> int:
        """The ``.tflite`` file predicted at the precision (:func:`search_space.tflite_size.predicted_tflite_bytes`)."""
        if self._tflite is None:
            self._tflite = predicted_tflite_bytes(self._resolved(), cast(ArenaPrecision, self.precision))
        return self._tflite


@dataclass(frozen=True, slots=True)
class Constraint:
    """A condition on a child: the figure it judges, the limit it is held to, and how it says so."""

    name: str
    description: str
    """What a child must satisfy, as the API documents it."""
    measure: Callable[[Figures], int]
    """The child's figure."""
    limit: Callable[[Limits], int]
    """The most the figure may be."""
    rejection: Callable[[int, int, str], str]
    """A rejected child's reason, of its figure, the limit and the precision: ``sram: 1,108,480 > 327,680 bytes
    (fp32 arena)``."""
    shortfall: Callable[[int, int, str], str]
    """What a network that breaks it needs, for admission: ``needs a 49,477-byte fp32 arena, over the device's
    32,768 bytes``."""
    within: Callable[[int, str], str]
    """What meeting it means, for admission: ``fit the device's 32,768 bytes of SRAM as an fp32 arena``."""
    required: bool = False
    """Whether every search has it."""


@dataclass(frozen=True, slots=True)
class Violation:
    """A constraint a child breaks: which, the child's figure, the limit, and the reason recorded."""

    constraint: str
    value: int
    limit: int
    reason: str


CONSTRAINTS: Registry[Constraint] = Registry("constraint")
LATENCY = CONSTRAINTS.register(Constraint(
    "latency", "Flops at most the run's threshold (the paper's eq. 4; required)",
    measure=lambda f: f.flops, limit=lambda lim: lim.flops_threshold,
    rejection=lambda value, limit, precision: f"{REJECTED_OVER_THRESHOLD}: {value} > {limit} flops",
    shortfall=lambda value, limit, precision: f"has {value:,} flops, over the threshold of {limit:,}",
    within=lambda limit, precision: f"fit under the threshold of {limit:,} flops",
    required=True)).name
SRAM = CONSTRAINTS.register(Constraint(
    "sram", "the TensorFlow Lite Micro arena predicted at the search's precision fits the device's SRAM",
    measure=lambda f: f.arena_bytes, limit=lambda lim: lim.sram_bytes,
    rejection=lambda value, limit, precision: f"sram: {value:,} > {limit:,} bytes ({precision} arena)",
    shortfall=lambda value, limit, precision: (f"needs a {value:,}-byte {precision} arena, over the device's "
                                               f"{limit:,} bytes"),
    within=lambda limit, precision: f"fit the device's {limit:,} bytes of SRAM with an {precision} arena")).name
FLASH = CONSTRAINTS.register(Constraint(
    "flash", "the .tflite file predicted at the search's precision fits the device's flash",
    measure=lambda f: f.tflite_bytes, limit=lambda lim: lim.flash_bytes,
    rejection=lambda value, limit, precision: f"flash: {value:,} > {limit:,} bytes ({precision} .tflite)",
    shortfall=lambda value, limit, precision: (f"needs a {value:,}-byte {precision} .tflite, over the device's "
                                               f"{limit:,} bytes"),
    within=lambda limit, precision: f"fit the device's {limit:,} bytes of flash as an {precision} .tflite")).name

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


@dataclass(frozen=True, slots=True)
class Limits:
    """What one run's children are judged by: its Flops threshold, the device's memories, the search's precision
    and the constraints that apply (``ValueError`` naming an unregistered one)."""

    flops_threshold: int
    sram_bytes: int
    flash_bytes: int
    precision: str = PRECISIONS.default
    constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS

    def __post_init__(self) -> None:
        PRECISIONS.get(self.precision)
        for name in self.constraints:
            CONSTRAINTS.get(name)
        object.__setattr__(self, "constraints", in_order(self.constraints))

    @classmethod
    def on(cls, device: DeviceProfile, flops_threshold: int, precision: str = PRECISIONS.default,
           constraints: Sequence[str] = DEFAULT_CONSTRAINTS) -> Limits:
        """The limits of a run with ``flops_threshold`` on ``device``."""
        return cls(flops_threshold, device.sram_bytes, device.flash_bytes, precision, tuple(constraints))

    def figures(self, genome: Genome, flops: int | None = None) -> Figures:
        """``genome``'s figures at this precision (``flops`` when already counted)."""
        return Figures(genome, self.precision, flops)

    def check(self, name: str, figures: Figures) -> Violation | None:
        """Whether ``figures`` break constraint ``name`` (whether or not it applies to this run)."""
        constraint = CONSTRAINTS.get(name)
        value, limit = constraint.measure(figures), constraint.limit(self)
        if value <= limit:
            return None
        return Violation(name, value, limit, constraint.rejection(value, limit, self.precision))

    def violation(self, genome: Genome | Figures, flops: int | None = None) -> Violation | None:
        """The first constraint (in order) the genome breaks, ``None`` when it meets them all.

        A figure is worked out only when a constraint asks for it, so a genome over the Flops
        threshold costs no arena prediction.
        """
        figures = genome if isinstance(genome, Figures) else self.figures(genome, flops)
        for name in self.constraints:
            broken = self.check(name, figures)
            if broken is not None:
                return broken
        return None

    def fits_device(self, figures: Figures) -> bool:
        """Whether the network runs on the device at this precision: its arena in SRAM and its file in flash."""
        return figures.arena_bytes <= self.sram_bytes and figures.tflite_bytes <= self.flash_bytes

    def only(self, names: Sequence[str]) -> Limits:
        """These limits with only those of ``names`` that apply (e.g. the memory ones, for admission)."""
        return dataclasses.replace(self, constraints=tuple(c for c in self.constraints if c in names))

    def wanted(self) -> str:
        """What a child must be, for error messages: ``under 13400000 flops`` and, when a memory applies,
        ``that fit the device's 327,680 bytes of SRAM with an int8 arena and ...``."""
        memory = [CONSTRAINTS.get(n).within(CONSTRAINTS.get(n).limit(self), self.precision)
                  for n in self.constraints if n != LATENCY]
        under = f"under {self.flops_threshold} flops"
        return f"{under} that {' and '.join(memory)}" if memory else under
