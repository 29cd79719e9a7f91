"""The search request's strategy, mutation reach, fidelity, precision and constraints, from the registries of
``search_space``.

:data:`StrategyName`, :data:`ReachName`, :data:`FidelityName`, :data:`PrecisionName` and
:data:`ConstraintName` are strings checked against
their registry when a request is validated, and documented in OpenAPI with the names
registered when the document is built (so a strategy registered after this module was
imported is accepted and listed too). An unknown name is refused as a ``Literal`` refuses
it (``literal_error``, "Input should be 'evolution', 'random' or 'aging'").

:func:`parameter_fields` are the request fields of every registered strategy's and
fidelity's parameters; :func:`concept_problems` checks that a request sets only the
parameters of its own strategy and fidelity, that they go together and that ``inherit`` is
allowed; :func:`concept_params` is what a search records of them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Annotated, Any

from pydantic import Field, GetCoreSchemaHandler, GetJsonSchemaHandler
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import PydanticCustomError, core_schema

from core.request_fields import PARAMETER_OF
from search_space.concepts import CONSTRAINTS, FIDELITIES, PRECISIONS, REACHES, STRATEGIES, parameters
from search_space.registry import Parameter, Registry, resolve_parameters, spoken


def _choices(registry: Registry[Any]) -> str:
    """``evolution (what it does; default), random (what it does) or aging (...)``."""
    return spoken([f"{item.name} ({item.description}{'; default' if item.name == registry.default else ''})"
                   for item in registry])


def _listed(registry: Registry[Any]) -> str:
    """``latency (what it is), sram (...) or flash (...)``, with no default (a list's default is the field's)."""
    return spoken([f"{item.name} ({item.description})" for item in registry])


class Registered:
    """Annotation: a name of ``registry``, validated and documented as the registry is when asked."""

    def __init__(self, registry: Registry[Any], describe: Callable[[Registry[Any]], str]) -> None:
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


StrategyName = Annotated[str, Registered(STRATEGIES, lambda r: f"How each run proposes children: {_choices(r)}")]
ReachName = Annotated[str, Registered(REACHES, lambda r: f"How far a mutation moves: {_choices(r)}")]
FidelityName = Annotated[str, Registered(FIDELITIES, lambda r: f"How long children train: {_choices(r)}")]
PrecisionName = Annotated[str, Registered(PRECISIONS, lambda r: f"The format the team ships, which children's "
                                          f"predicted memory and the deliverable are of: {_choices(r)}")]
ConstraintName = Annotated[str, Registered(CONSTRAINTS, lambda r: f"What a child must satisfy to be trained: "
                                           f"{_listed(r)}")]

StrategyOut = Annotated[str, Registered(STRATEGIES, lambda r: f"How runs propose children: {', '.join(r.names())}")]
ReachOut = Annotated[str, Registered(REACHES, lambda r: f"How far a mutation moves: {', '.join(r.names())}")]
FidelityOut = Annotated[str, Registered(FIDELITIES, lambda r: "How long children train: " + spoken(
    [f"{item.name} ({item.description})" for item in r]))]
PrecisionOut = Annotated[str, Registered(PRECISIONS, lambda r: f"The format the team ships: {', '.join(r.names())}")]
ConstraintOut = Annotated[str, Registered(CONSTRAINTS, lambda r: f"A constraint every trained child met: "
                                          f"{_listed(r)}")]


def parameter_fields() -> dict[str, Any]:
    """``name → (type, Field)`` of every registered parameter, for :func:`pydantic.create_model`: an optional
    strict integer within its bounds, ``None`` (its default, worked out from the request) when left out.

    Its schema names its owners (:data:`core.request_fields.PARAMETER_OF`: ``{"strategy": ["aging"]}``; the
    concept is the request field that names the owner), so that a form offers it only while an owner is chosen.
    """
    seen: dict[str, Parameter] = {}
    owners: dict[str, dict[str, list[str]]] = {}
    for owned in parameters():
        p = owned.parameter
        if seen.setdefault(p.name, p) != p:  # one request field cannot have two sets of bounds
            raise ValueError(f"parameter {p.name!r} of {owned.concept} {owned.owner!r} differs from another's "
                             "of the same name")
        owners.setdefault(p.name, {}).setdefault(owned.concept, []).append(owned.owner)
    fields: dict[str, Any] = {}
    for name, p in seen.items():
        extra: dict[str, Any] = {PARAMETER_OF: owners[name]}
        fields[name] = (int | None, Field(default=None, ge=p.minimum, le=p.maximum, strict=True,
                                          description=p.description, json_schema_extra=extra))
    return fields


def _given(values: Mapping[str, Any], names: list[str]) -> list[str]:
    return [name for name in names if values.get(name) is not None]


def concept_problems(values: Mapping[str, Any]) -> str | None:
    """Why a request's strategy, fidelity, their parameters and ``inherit`` do not go together (``None``: they do).

    ``values`` is the request's fields by name.
    """
    strategy, fidelity = STRATEGIES.get(values["strategy"]), FIDELITIES.get(values["fidelity"])
    own = {p.name for p in (*strategy.parameters, *fidelity.parameters)}
    for other in STRATEGIES:
        names = [p.name for p in other.parameters]
        if other.name != strategy.name and set(_given(values, names)) - own:
            what = f"{spoken(names, last='and')} {'are parameters' if len(names) > 1 else 'is a parameter'}"
            return f"{what} of the {other.name} strategy, not of {strategy.name!r}"
    try:
        strategy.check(resolve_parameters(strategy.parameters, values, values["children"]))
    except ValueError as exc:
        return str(exc)
    for kind in FIDELITIES:
        names = [p.name for p in kind.parameters]
        if kind.name != fidelity.name and set(_given(values, names)) - own:
            what = f"{spoken(names, last='and')} {'are parameters' if len(names) > 1 else 'is a parameter'}"
            return f"{what} of fidelity {kind.name!r}, not of {fidelity.name!r}"
    if values["inherit"] and not strategy.inherits:
        able = spoken([s.name for s in STRATEGIES if s.inherits])
        return f"inherit: {strategy.no_inherit_reason}; use {able}"
    return None


def concept_params(values: Mapping[str, Any]) -> dict[str, int] | None:
    """What a search records of its strategy's and fidelity's parameters, defaults filled in (``None``: none)."""
    strategy, fidelity = STRATEGIES.get(values["strategy"]), FIDELITIES.get(values["fidelity"])
    params = resolve_parameters(strategy.parameters, values, values["children"])
    params |= resolve_parameters(fidelity.parameters, values, values["children"])
    return params or None
