"""The search space: admissible values of every genome field, as data.

Numeric ranges are integer intervals (any integer inside is admissible; the input
size must also be even). The mutation steps say how the search moves through the
space, not what it contains. Every field can be overridden per search with
:meth:`SearchSpace.from_overrides`.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from search_space.genome import (
    ACTIVATIONS,
    MAX_BLOCKS,
    MAX_CHANNELS,
    MAX_INPUT_SIZE,
    MAX_KERNEL_SIZE,
    MIN_STRIDE2_BLOCKS,
    STRIDES,
    Activation,
    Block,
    Genome,
    Stride,
)

# The structural limits of a genome (search_space.genome): a space may narrow them, never
# widen them, or it could draw genomes that cannot be built.
RANGE_LIMITS: dict[str, tuple[int, int]] = {
    "input_size": (1, MAX_INPUT_SIZE),
    "num_blocks": (0, MAX_BLOCKS),
    "kernel_size": (1, MAX_KERNEL_SIZE),
    "expand_filters": (1, MAX_CHANNELS),
    "filters": (1, MAX_CHANNELS),
    "head_filters": (1, MAX_CHANNELS),
}


@dataclass(frozen=True, slots=True)
class IntRange:
    """An inclusive integer interval ``[low, high]`` and the mutation step through it."""

    low: int
    high: int
    step: int = 1

    def __post_init__(self) -> None:
        if self.low > self.high:
            raise ValueError(f"range: low {self.low} is above high {self.high}")
        if self.step < 1:
            raise ValueError(f"range: step must be at least 1 (got {self.step})")

    def __contains__(self, value: object) -> bool:
        return isinstance(value, int) and not isinstance(value, bool) and self.low <= value <= self.high

    def to_dict(self) -> dict[str, int]:
        return {"low": self.low, "high": self.high, "step": self.step}


@dataclass(frozen=True, slots=True)
class SearchSpace:
    input_size: IntRange = IntRange(32, 64, 2)
    num_blocks: IntRange = IntRange(2, 20, 1)
    kernel_size: IntRange = IntRange(2, 12, 1)
    expand_filters: IntRange = IntRange(8, 256, 8)
    filters: IntRange = IntRange(8, 64, 4)
    head_filters: IntRange = IntRange(4, 32, 2)
    strides: tuple[Stride, ...] = STRIDES
    activations: tuple[Activation, ...] = ACTIVATIONS
    even_input_size: bool = True

    def __post_init__(self) -> None:
        for name, (low, high) in RANGE_LIMITS.items():
            r: IntRange = getattr(self, name)
            if r.low < low or r.high > high:
                raise ValueError(f"{name}: [{r.low}, {r.high}] must lie within [{low}, {high}]")
        if self.num_blocks.high < MIN_STRIDE2_BLOCKS:
            raise ValueError(f"num_blocks: high must be at least {MIN_STRIDE2_BLOCKS}")
        if 2 not in self.strides:
            raise ValueError("strides: must include 2 (a genome needs two stride-2 blocks)")
        if not set(self.strides) <= {1, 2}:
            raise ValueError(f"strides: only 1 and 2 are supported (got {list(self.strides)})")
        unknown = set(self.activations) - set(ACTIVATIONS)
        if not self.activations or unknown:
            raise ValueError(f"activations: must be a non-empty subset of {list(ACTIVATIONS)}")
        if self.even_input_size and not self.input_sizes():
            raise ValueError("input_size: the range holds no even size")

    def input_sizes(self) -> list[int]:
        r = self.input_size
        return [s for s in range(r.low, r.high + 1) if not self.even_input_size or s % 2 == 0]

    # -- overrides -----------------------------------------------------------------
    @classmethod
    def from_overrides(cls, overrides: Mapping[str, Any] | None) -> SearchSpace:
        """The default space with some fields replaced, e.g. ``{"input_size": {"low": 40, "high": 48}}``."""
        if not overrides:
            return cls()
        default = cls()
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in {f.name for f in dataclasses.fields(cls)}:
                raise ValueError(f"search_space.{key}: is not a search-space field")
            current = getattr(default, key)
            if isinstance(current, IntRange):
                if not isinstance(value, Mapping) or not set(value) <= {"low", "high", "step"}:
                    raise ValueError(f"search_space.{key}: must be an object with low, high and optional step")
                merged = {**current.to_dict(), **value}
                for part, number in merged.items():
                    if isinstance(number, bool) or not isinstance(number, int):
                        raise ValueError(f"search_space.{key}.{part}: must be an integer (got {number!r})")
                try:
                    changes[key] = IntRange(**merged)
                except ValueError as exc:
                    raise ValueError(f"search_space.{key}: {str(exc).removeprefix('range: ')}") from None
            elif isinstance(current, tuple):
                changes[key] = _choices(key, value)
            else:
                if not isinstance(value, bool):
                    raise ValueError(f"search_space.{key}: must be true or false")
                changes[key] = value
        try:
            return dataclasses.replace(default, **changes)
        except ValueError as exc:
            raise ValueError(f"search_space.{exc}") from None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.to_dict() if isinstance(value, IntRange) else (
                list(value) if isinstance(value, tuple) else value
            )
        return out


DEFAULT_SPACE = SearchSpace()

_CHOICES: dict[str, tuple[object, ...]] = {"strides": STRIDES, "activations": ACTIVATIONS}
"""The values each list field of a space may hold (a space picks a non-empty subset)."""


def _choices(key: str, value: object) -> tuple[Any, ...]:
    """A list override as a tuple of distinct allowed values, exactly typed (no ``2.0`` or ``true`` for 2)."""
    allowed = _CHOICES[key]
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ValueError(f"search_space.{key}: must be a list")
    if len(value) > len(allowed):
        raise ValueError(f"search_space.{key}: at most {len(allowed)} values (got {len(value)})")
    for item in value:
        if type(item) is not type(allowed[0]) or item not in allowed:
            raise ValueError(f"search_space.{key}: {item!r} is not one of {list(allowed)}")
    if len(set(value)) != len(value):
        raise ValueError(f"search_space.{key}: values must be distinct (got {list(value)})")
    return tuple(value)


def space_violations(genome: Genome, space: SearchSpace = DEFAULT_SPACE) -> list[str]:
    """Every way ``genome`` leaves ``space``, as ``field: reason`` strings (empty when inside)."""
    problems: list[str] = []
    if genome.input_size not in space.input_size or (space.even_input_size and genome.input_size % 2):
        even = " and even" if space.even_input_size else ""
        r = space.input_size
        problems.append(f"input_size: {genome.input_size} is not in [{r.low}, {r.high}]{even}")
    if genome.head_filters not in space.head_filters:
        r = space.head_filters
        problems.append(f"head_filters: {genome.head_filters} is not in [{r.low}, {r.high}]")
    if len(genome.blocks) not in space.num_blocks:
        r = space.num_blocks
        problems.append(f"blocks: {len(genome.blocks)} blocks is not in [{r.low}, {r.high}]")
    for i, b in enumerate(genome.blocks):
        for name in ("kernel_size", "expand_filters", "filters"):
            r = getattr(space, name)
            value = getattr(b, name)
            if value not in r:
                problems.append(f"blocks[{i}].{name}: {value} is not in [{r.low}, {r.high}]")
        if b.stride not in space.strides:
            problems.append(f"blocks[{i}].stride: {b.stride} is not one of {list(space.strides)}")
        if b.activation not in space.activations:
            problems.append(f"blocks[{i}].activation: {b.activation} is not one of {list(space.activations)}")
    return problems


def in_search_space(genome: Genome, space: SearchSpace = DEFAULT_SPACE) -> bool:
    return not space_violations(genome, space)


def minimal_parent(space: SearchSpace = DEFAULT_SPACE) -> Genome:
    """The search's starting point: the fewest blocks (all stride 2) at the smallest widths and input.

    The paper starts from a minimal configuration to prioritise fast networks.
    """
    kernel = min(max(3, space.kernel_size.low), space.kernel_size.high)
    n_blocks = max(space.num_blocks.low, MIN_STRIDE2_BLOCKS)
    block = Block(
        expand_filters=space.expand_filters.low,
        kernel_size=kernel,
        stride=2,
        activation=space.activations[0],
        filters=space.filters.low,
    )
    other_stride: Stride = 1 if 1 in space.strides else 2
    two: Stride = 2
    first_stride = [two] * MIN_STRIDE2_BLOCKS + [other_stride] * (n_blocks - MIN_STRIDE2_BLOCKS)
    blocks = tuple(dataclasses.replace(block, stride=s) for s in first_stride)
    return Genome(input_size=space.input_sizes()[0], head_filters=space.head_filters.low, blocks=blocks)


def random_genome(rng: random.Random, space: SearchSpace = DEFAULT_SPACE) -> Genome:
    """A genome drawn uniformly field by field from ``space`` (for tests and calibration sets)."""
    n = rng.randint(max(space.num_blocks.low, MIN_STRIDE2_BLOCKS), space.num_blocks.high)
    stride2 = set(rng.sample(range(n), MIN_STRIDE2_BLOCKS))
    blocks = tuple(
        Block(
            expand_filters=rng.randint(space.expand_filters.low, space.expand_filters.high),
            kernel_size=rng.randint(space.kernel_size.low, space.kernel_size.high),
            stride=2 if i in stride2 else rng.choice(space.strides),
            activation=rng.choice(space.activations),
            filters=rng.randint(space.filters.low, space.filters.high),
        )
        for i in range(n)
    )
    return Genome(
        input_size=rng.choice(space.input_sizes()),
        head_filters=rng.randint(space.head_filters.low, space.head_filters.high),
        blocks=blocks,
    )
