"""The search request's objective, strategy, mutation reach, fidelity, precision, start and constraints, from the
registries of ``search_space``.

:data:`ObjectiveName`, :data:`StrategyName`, :data:`ReachName`, :data:`FidelityName`,
:data:`PrecisionName`, :data:`StartName` and :data:`ConstraintName` are strings checked against their registry
when a request is validated, and documented in OpenAPI with the names registered when the
document is built (so a strategy registered after this module was imported is accepted and
listed too). An unknown name is refused as a ``Literal`` refuses it (``literal_error``,
"Input should be 'evolution', 'random' or 'aging'"). A strategy is any a search may run
(:data:`search_space.concepts.ALL_STRATEGIES`: the registered ones, then the objectives' own,
``nsga2``); whether it goes with the request's objective is :func:`concept_problems`'s to say.

:func:`parameter_fields` are the request fields of every registered strategy's, fidelity's and
objective's parameters; :func:`concept_problems` checks that a request's strategy goes with its
objective, that it sets only the parameters of its own strategy, fidelity and objective, that
they go together, that ``inherit`` is allowed and that ``prune`` goes with the fidelity (full only);
:func:`concept_params` is what a search
records of them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from functools import cache
from typing import Annotated, Any, Protocol

from pydantic import Field, GetCoreSchemaHandler, GetJsonSchemaHandler
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import PydanticCustomError, core_schema

from core.request_fields import PARAMETER_OF
from search_space.concepts import (
    ALL_STRATEGIES,
    CONSTRAINTS,
    FIDELITIES,
    OBJECTIVES,
    PRECISIONS,
    REACHES,
    STARTS,
    STRATEGIES,
    choosing_objectives,
    own_strategy,
    parameters,
    strategy_of,
)
from search_space.registry import Parameter, Problem, resolve_parameters, spoken
from search_space.strategies import Strategy


class _Item(Protocol):
    @property
    def name(self) -> str: ...

    @property
    def description(self) -> str: ...


class Choices(Protocol):
    """What :class:`Registered` reads of a registry (a :class:`~search_space.registry.Registry`, or
    :data:`~search_space.concepts.ALL_STRATEGIES`)."""

    def names(self) -> tuple[str, ...]: ...

    @property
    def default(self) -> str: ...

    def __contains__(self, name: object) -> bool: ...

    def __iter__(self) -> Iterator[Any]: ...


def _choices(registry: Choices) -> str:
    """``evolution (what it does; default), random (what it does) or aging (...)``."""
    return spoken([f"{item.name} ({item.description}{'; default' if item.name == registry.default else ''})"
                   for item in registry])


def _listed(registry: Choices) -> str:
    """``latency (what it is), sram (...) or flash (...)``, with no default (a list's default is the field's)."""
    return spoken([f"{item.name} ({item.description})" for item in registry])


def _strategies(registry: Choices) -> str:
    """Each strategy with what it does; the default, or the objective whose own strategy it is."""
    own = {s.name: o.name for o in OBJECTIVES if (s := own_strategy(o)) is not None}
    notes = {item.name: "; default" if item.name == registry.default else
             f"; objective {own[item.name]}'s own" if item.name in own else "" for item in registry}
    return spoken([f"{item.name} ({item.description}{notes[item.name]})" for item in registry])


class Registered:
    """Annotation: a name of ``registry``, validated and documented as the registry is when asked."""

    def __init__(self, registry: Choices, describe: Callable[[Choices], str]) -> None:
        self.registry = registry
        self.describe = describe

    def _validate(self, value: Any) -> str:
        if not isinstance(value, str) or value not in self.registry:
            names = spoken(self.registry.names(), quote=True)
            raise PydanticCustomError("literal_error", "Input should be {expected}", {"expected": names})
        return value

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(
            self._validate, serialization=core_schema.plain_serializer_function_ser_schema(str))

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return {"type": "string", "enum": list(self.registry.names()), "description": self.describe(self.registry)}


ObjectiveName = Annotated[str, Registered(OBJECTIVES, lambda r: f"What the search optimises: {_choices(r)}")]
StrategyName = Annotated[str, Registered(ALL_STRATEGIES, lambda r: (
    f"How each run proposes children, under objective {spoken(choosing_objectives())} (another objective evolves "
    f"by its own, the default when left out): {_strategies(r)}"))]
ReachName = Annotated[str, Registered(REACHES, lambda r: f"How far a mutation moves: {_choices(r)}")]
FidelityName = Annotated[str, Registered(FIDELITIES, lambda r: f"How long children train: {_choices(r)}")]
PrecisionName = Annotated[str, Registered(PRECISIONS, lambda r: f"The format the team ships, which children's "
                                          f"predicted memory and the deliverable are of: {_choices(r)}")]
StartName = Annotated[str, Registered(STARTS, lambda r: f"Where each run starts: {_choices(r)}")]
ConstraintName = Annotated[str, Registered(CONSTRAINTS, lambda r: f"What a child must satisfy to be trained: "
                                           f"{_listed(r)}")]

ObjectiveOut = Annotated[str, Registered(OBJECTIVES, lambda r: f"What the search optimises: {_listed(r)}")]
StrategyOut = Annotated[str, Registered(ALL_STRATEGIES, lambda r: f"How runs propose children: "
                                        f"{', '.join(r.names())}")]
ReachOut = Annotated[str, Registered(REACHES, lambda r: f"How far a mutation moves: {', '.join(r.names())}")]
FidelityOut = Annotated[str, Registered(FIDELITIES, lambda r: f"How long children train: {_listed(r)}")]
PrecisionOut = Annotated[str, Registered(PRECISIONS, lambda r: f"The format the team ships: {', '.join(r.names())}")]
StartOut = Annotated[str, Registered(STARTS, lambda r: f"Where each run started: {', '.join(r.names())}")]
ConstraintOut = Annotated[str, Registered(CONSTRAINTS, lambda r: f"A constraint every trained child met: "
                                          f"{_listed(r)}")]


def strategy_owners() -> dict[str, Any]:
    """The :data:`~core.request_fields.PARAMETER_OF` of the ``strategy`` field: the objectives under which a request
    chooses its strategy (a form offers it while one of them is chosen)."""
    return {"objective": list(choosing_objectives())}


def _registered_parameters() -> tuple[dict[str, Parameter], dict[str, dict[str, list[str]]]]:
    """Every registered parameter by name, and its owners by concept (``{"strategy": ["aging"], ...}``)."""
    seen: dict[str, Parameter] = {}
    owners: dict[str, dict[str, list[str]]] = {}
    for owned in parameters():
        p = owned.parameter
        if seen.setdefault(p.name, p) != p:  # one request field cannot have two sets of bounds
            raise ValueError(f"parameter {p.name!r} of {owned.concept} {owned.owner!r} differs from another's "
                             "of the same name")
        owners.setdefault(p.name, {}).setdefault(owned.concept, []).append(owned.owner)
    return seen, owners


def reported_parameter_fields() -> dict[str, Any]:
    """``name → (type, Field)`` of every registered parameter as a search reports it: the value it ran with, or
    ``null`` where none of the search's strategy, fidelity and objective has it."""
    seen, owners = _registered_parameters()
    return {name: (int | None, Field(description=f"{p.description}; null where the search's "
                                     f"{spoken(list(owners[name]), last='and')} have no {name}"))
            for name, p in seen.items()}


@cache
def _reported_names() -> tuple[str, ...]:
    """The parameters a search reports: the fields :func:`reported_parameter_fields` gave the model at import."""
    return tuple(_registered_parameters()[0])


def reported_parameters(stored: Mapping[str, int] | None) -> dict[str, int | None]:
    """Every reported parameter's value in a search's stored parameters (``None`` where it has none)."""
    return {name: (stored or {}).get(name) for name in _reported_names()}


def parameter_fields() -> dict[str, Any]:
    """``name → (type, Field)`` of every registered parameter, for :func:`pydantic.create_model`: an optional
    strict integer within its bounds, ``None`` (its default, worked out from the request) when left out.

    Its schema names its owners (:data:`core.request_fields.PARAMETER_OF`: ``{"strategy": ["aging"],
    "objective": ["pareto"]}``; the concept is the request field that names the owner), so that a form offers it
    only while an owner is chosen.
    """
    seen, owners = _registered_parameters()
    fields: dict[str, Any] = {}
    for name, p in seen.items():
        extra: dict[str, Any] = {PARAMETER_OF: owners[name]}
        fields[name] = (int | None, Field(default=None, ge=p.minimum, le=p.maximum, strict=True,
                                          description=p.description, json_schema_extra=extra))
    return fields


def _given(values: Mapping[str, Any], names: list[str]) -> list[str]:
    return [name for name in names if values.get(name) is not None]


def _parameters_of(names: list[str]) -> str:
    return f"{spoken(names, last='and')} {'are parameters' if len(names) > 1 else 'is a parameter'}"


def run_strategy(values: Mapping[str, Any], given: bool) -> str:
    """The name of the strategy a request's runs propose children by: its objective's, given its ``strategy``
    (``given``: whether the request set it; else the objective's default). ``ValueError`` starting ``strategy:``
    when the strategy does not go with the objective."""
    return strategy_of(values.get("objective", OBJECTIVES.default), values["strategy"] if given else None).name


def concept_problems(values: Mapping[str, Any], strategy_given: bool = True) -> Problem | None:
    """Why a request's objective, strategy, fidelity, their parameters, ``inherit``, ``prune``, ``start`` and
    ``warm_start`` do not go together (``None``: they do): the location of the field to name (empty: the request as
    a whole), and the message.

    ``values`` is the request's fields by name; ``strategy_given``: whether the request set its ``strategy``
    (else its objective's default strategy is the one judged).
    """
    objective = OBJECTIVES.get(values.get("objective", OBJECTIVES.default))
    try:
        strategy = ALL_STRATEGIES.get(run_strategy(values, strategy_given))
    except ValueError as exc:
        owners = {s.name: o.name for o in OBJECTIVES if (s := own_strategy(o)) is not None}
        owner = owners.get(values["strategy"])
        if owner is not None:  # another objective's own strategy
            return ("strategy",), (f"{values['strategy']} is objective {owner}'s own strategy; under objective "
                                   f"{objective.name} choose {spoken(STRATEGIES.names())}")
        return ("strategy",), str(exc).removeprefix("strategy: ")
    fidelity = FIDELITIES.get(values["fidelity"])
    own = {p.name for p in (*strategy.parameters, *fidelity.parameters, *objective.parameters)}
    for other in ALL_STRATEGIES:
        names = [p.name for p in other.parameters]
        if other.name != strategy.name and set(_given(values, names)) - own:
            return (), f"{_parameters_of(names)} of the {other.name} strategy, not of {strategy.name!r}"
    try:
        strategy.check(resolve_parameters(strategy.parameters, values, values["children"]))
    except ValueError as exc:
        return (), str(exc)
    for kind in FIDELITIES:
        names = [p.name for p in kind.parameters]
        if kind.name != fidelity.name and set(_given(values, names)) - own:
            return (), f"{_parameters_of(names)} of fidelity {kind.name!r}, not of {fidelity.name!r}"
    for other_objective in OBJECTIVES:
        names = [p.name for p in other_objective.parameters]
        stray = [name for name in _given(values, names) if name not in own]
        if other_objective.name != objective.name and stray:
            return (stray[0],), (f"{_parameters_of(names)} of objective {other_objective.name!r}, not of "
                                 f"{objective.name!r}")
    if values["inherit"] and not strategy.inherits:
        able = spoken([s.name for s in STRATEGIES if s.inherits])
        return (), f"inherit: {strategy.no_inherit_reason}; use {able}"
    if values.get("prune") and fidelity.in_rungs:
        return ("prune",), (f"prune stops full-fidelity children by their learning curve, and fidelity "
                            f"{fidelity.name!r} already stops children early; use fidelity {FIDELITIES.default!r} "
                            f"or leave prune false")
    return _start_problem(values, strategy)


def _start_problem(values: Mapping[str, Any], strategy: Strategy) -> Problem | None:
    """Why the request's ``start`` or ``warm_start`` does not go with its strategy (one without a start)."""
    if strategy.has_start:
        return None
    if values.get("start", STARTS.default) != STARTS.default:
        return ("start",), f"{values['start']} with strategy {strategy.name}: {strategy.no_start_reason}"
    if values.get("warm_start"):
        return ("warm_start",), f"strategy {strategy.name}: {strategy.no_start_reason}"
    return None


def concept_params(values: Mapping[str, Any], strategy_given: bool = True) -> dict[str, int] | None:
    """What a search records of its strategy's, fidelity's and objective's parameters, defaults filled in (``None``:
    none)."""
    objective = OBJECTIVES.get(values.get("objective", OBJECTIVES.default))
    strategy = ALL_STRATEGIES.get(run_strategy(values, strategy_given))
    fidelity = FIDELITIES.get(values["fidelity"])
    params = resolve_parameters(strategy.parameters, values, values["children"])
    params |= resolve_parameters(fidelity.parameters, values, values["children"])
    params |= resolve_parameters(objective.parameters, values, values["children"])
    return params or None
