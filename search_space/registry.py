"""Registries of the search's concepts: one object per strategy, fidelity and mutation reach (pure, no I/O).

A concept's objects are registered by name in a :class:`Registry`; everything outside
``search_space`` that needs a name, a parameter or a behaviour (the request schema and its
OpenAPI document, admission, the planner, the database's CHECK constraints, the CLI, the
demo, the dashboard) asks the registry instead of spelling it. Adding a strategy is one
module that calls :meth:`Registry.register` (see :mod:`search_space.strategies`).

A name has the form :data:`NAME_PATTERN` (at most :data:`MAX_NAME_LENGTH` characters): the
database checks the form, the application checks that the name is registered.

A :class:`Parameter` is a request field of the object that owns it (``population`` of
``aging``, ``eta`` of ``halving``): an integer within bounds, optional in the request, its
default worked out from the request (:meth:`Parameter.default`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

MAX_NAME_LENGTH = 16
NAME_PATTERN = r"[a-z][a-z0-9_]*"
"""A registered name: lower-case letters, digits and underscores, a letter first."""

Problem = tuple[tuple[str | int, ...], str]
"""A reason a search cannot run: the location of the field in the request body, and the message."""


class Named(Protocol):
    @property
    def name(self) -> str: ...


N = TypeVar("N", bound=Named)


@dataclass(frozen=True, slots=True)
class Parameter:
    """An integer parameter of a strategy or fidelity: a request field of the same name."""

    name: str
    description: str
    """What it is, with its default, as the API documents it (e.g. ``aging only: the population P ...``)."""
    minimum: int
    maximum: int
    default: Callable[[int, Mapping[str, int]], int]
    """Its value when the request leaves it out: of the request's ``children`` and the owner's parameters
    resolved before it (in the owner's order)."""
    label: str = ""
    """The word a display puts before its value (``tournament 2``); empty: its name."""

    @property
    def display(self) -> str:
        return self.label or self.name


def resolve_parameters(parameters: Sequence[Parameter], given: Mapping[str, int | None],
                       children: int) -> dict[str, int]:
    """Every parameter's value: the given one, else its default (in order, so a default may use an earlier one)."""
    values: dict[str, int] = {}
    for parameter in parameters:
        value = given.get(parameter.name)
        values[parameter.name] = value if value is not None else parameter.default(children, values)
    return values


def spoken(names: Sequence[str], quote: bool = False, last: str = "or") -> str:
    """``a, b or c`` (``'a', 'b' or 'c'`` quoted), as pydantic lists a Literal's values."""
    words = [f"'{n}'" if quote else n for n in names]
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} {last} {words[-1]}"


class Registry(Generic[N]):
    """The objects of one concept by name, in registration order; the first registered is the default."""

    def __init__(self, concept: str) -> None:
        self.concept = concept
        self._items: dict[str, N] = {}

    def register(self, item: N) -> N:
        """Add ``item`` under its name (returned, so a module may write ``X = REGISTRY.register(X())``).

        ``ValueError`` when the name is taken or not of the form :data:`NAME_PATTERN`.
        """
        name = item.name
        if not re.fullmatch(NAME_PATTERN, name) or len(name) > MAX_NAME_LENGTH:
            raise ValueError(f"{self.concept} name {name!r}: must match {NAME_PATTERN}, "
                             f"at most {MAX_NAME_LENGTH} characters")
        if name in self._items:
            raise ValueError(f"{self.concept} {name!r} is already registered")
        self._items[name] = item
        return item

    def unregister(self, name: str) -> None:
        """Remove ``name`` (a test's throwaway object); ``KeyError`` when it is not registered."""
        del self._items[name]

    def get(self, name: str) -> N:
        """The object named ``name``; ``ValueError`` listing the registered names otherwise."""
        try:
            return self._items[name]
        except KeyError:
            raise ValueError(f"{self.concept}: must be one of {', '.join(self._items)} (got {name!r})") from None

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    @property
    def default(self) -> str:
        return next(iter(self._items))

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[N]:
        return iter(tuple(self._items.values()))
