"""The fields of a request body as a form or a command line offers them, read from the body's JSON schema.

The dashboard's submit form and ``affnas submit`` both derive their fields from the OpenAPI
document's schema of ``POST /searches`` (the form from the app's own document, the command
line from the ``/openapi.json`` of the server it talks to), so a field added to the request
model is offered by both, with the API's default, bounds, choices and description, and a
value the API refuses is refused with the API's own message. Nothing here knows a field by
name: :func:`request_fields` reads whatever the schema holds.

Two extensions of the schema say what JSON Schema cannot (the request model sets them):

- :data:`CHOICES_FROM` (``"x-choices-from": "/datasets"``): the API path, under the API
  prefix, whose answer (a list of objects with a ``name``) lists the values the field may
  take for the team asking (a form offers them; the document's own ``enum``, if any, is
  the same for every team and is not used).
- :data:`PARAMETER_OF` (``"x-parameter-of": {"strategy": ["aging"]}``): the request fields
  and values the field is a parameter of: a form offers it only while one of them is chosen.

Pure: no I/O, no pydantic; the document is a JSON value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

CHOICES_FROM = "x-choices-from"
PARAMETER_OF = "x-parameter-of"

JsonSchema = Mapping[str, Any]


class FieldKind(StrEnum):
    """How a field's value is entered (and sent: the JSON type in brackets)."""

    CHOICE = "choice"  # one of its choices [the choice's JSON value]
    CHOICES = "choices"  # any of its choices [a list of them]
    BOOLEAN = "boolean"  # [true or false]
    INTEGER = "integer"  # [an integer]
    NUMBER = "number"  # [a number]
    NUMBERS = "numbers"  # a comma-separated list [a list of numbers, integers if item_kind is integer]
    TEXT = "text"  # [a string]
    JSON = "json"  # anything else (an object, say), entered as JSON text [that JSON]


class SchemaError(ValueError):
    """The document has no schema of the request body asked for: not the API's document (or not of this version)."""


@dataclass(frozen=True, slots=True)
class RequestField:
    """One field of a request body: what a form or a command line needs to offer it."""

    name: str
    kind: FieldKind
    description: str
    required: bool
    has_default: bool = False
    """Whether the schema gives a default (a nullable field without one is worked out by the server when left out)."""
    default: Any = None
    nullable: bool = False
    choices: tuple[Any, ...] = ()
    """CHOICE: the values; CHOICES: the values an item may take (empty with :attr:`choices_from`)."""
    choices_from: str | None = None
    """The API path (under its prefix) that lists the values for the team asking (see :data:`CHOICES_FROM`)."""
    item_kind: FieldKind | None = None
    """NUMBERS: INTEGER or NUMBER."""
    minimum: float | None = None
    """Of the value (INTEGER, NUMBER) or of each item (NUMBERS); ``exclusive_*`` excludes the bound itself."""
    maximum: float | None = None
    exclusive_minimum: float | None = None
    exclusive_maximum: float | None = None
    min_items: int | None = None
    max_items: int | None = None
    parameter_of: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    """``{"strategy": ("aging",)}``: offered while one of those fields has one of those values (empty: always)."""

    @property
    def bounds(self) -> str:
        """``1–1,000``, ``> 0 and ≤ 10``, ``≥ 1`` (of each item for a list); empty when unbounded."""
        low = [f"> {_number(self.exclusive_minimum)}"] if self.exclusive_minimum is not None else (
            [f"≥ {_number(self.minimum)}"] if self.minimum is not None else [])
        high = [f"< {_number(self.exclusive_maximum)}"] if self.exclusive_maximum is not None else (
            [f"≤ {_number(self.maximum)}"] if self.maximum is not None else [])
        if self.exclusive_minimum is None and self.exclusive_maximum is None and low and high:
            return f"{_number(self.minimum)}–{_number(self.maximum)}"
        return " and ".join(low + high)

    def as_json(self) -> dict[str, Any]:
        """The field as a JSON object (for the dashboard's scripts), its :attr:`bounds` spelled out."""
        return {
            "name": self.name, "kind": self.kind.value, "description": self.description, "required": self.required,
            "has_default": self.has_default, "default": self.default, "nullable": self.nullable,
            "choices": list(self.choices), "choices_from": self.choices_from,
            "item_kind": self.item_kind.value if self.item_kind else None, "minimum": self.minimum,
            "maximum": self.maximum, "exclusive_minimum": self.exclusive_minimum,
            "exclusive_maximum": self.exclusive_maximum, "min_items": self.min_items, "max_items": self.max_items,
            "bounds": self.bounds, "parameter_of": {k: list(v) for k, v in self.parameter_of.items()},
        }


def _number(value: float | None) -> str:
    if value is None:
        return ""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        value = int(value)
    return f"{value:,}" if isinstance(value, int) else str(value)


def request_fields(document: JsonSchema, method: str, path: str) -> list[RequestField]:
    """The fields of the JSON body of ``method path`` (e.g. ``"post", "/api/v1/searches"``) in an OpenAPI document.

    Raises :class:`SchemaError` when the document has no JSON body schema of that route.
    """
    try:
        operation = document["paths"][path][method.lower()]
        schema = operation["requestBody"]["content"]["application/json"]["schema"]
    except (KeyError, TypeError):
        raise SchemaError(f"the OpenAPI document has no JSON body of {method.upper()} {path}") from None
    components = document.get("components") or {}
    return schema_fields(schema, components.get("schemas") or {})


def schema_fields(schema: JsonSchema, definitions: Mapping[str, JsonSchema]) -> list[RequestField]:
    """The fields of an object ``schema``, in its order; ``definitions`` are the schemas a ``$ref`` names."""
    body = _resolved(schema, definitions)
    properties = body.get("properties")
    if not isinstance(properties, Mapping):
        raise SchemaError("the request body's schema is not an object with properties")
    required = set(body.get("required") or ())
    return [_field(name, prop, name in required, definitions) for name, prop in properties.items()]


def _resolved(schema: JsonSchema, definitions: Mapping[str, JsonSchema]) -> dict[str, Any]:
    """``schema`` with a ``$ref`` (or a one-item ``allOf``) replaced by what it names; its own keys win."""
    out = dict(schema)
    for _ in range(32):  # a chain of references, not a cycle
        if "$ref" in out:
            ref = str(out.pop("$ref"))
            target = definitions.get(ref.rsplit("/", 1)[-1])
            if target is None:
                raise SchemaError(f"the schema names {ref}, which the document does not define")
            out = {**target, **out}
        elif isinstance(out.get("allOf"), list) and len(out["allOf"]) == 1:
            [inner] = out.pop("allOf")
            out = {**inner, **out}
        else:
            return out
    raise SchemaError("the schema's references go round in a cycle")


def _field(name: str, schema: JsonSchema, required: bool, definitions: Mapping[str, JsonSchema]) -> RequestField:
    prop = _resolved(schema, definitions)
    nullable = False
    options = prop.get("anyOf") or prop.get("oneOf")
    if isinstance(options, list):
        alternatives = [_resolved(o, definitions) for o in options]
        values = [a for a in alternatives if a.get("type") != "null"]
        nullable = len(values) < len(alternatives)
        outer = {k: v for k, v in prop.items() if k not in ("anyOf", "oneOf")}
        prop = {**values[0], **outer} if len(values) == 1 else {**outer, "type": None}
    kinds = prop.get("type")
    if isinstance(kinds, list):  # {"type": ["integer", "null"]}
        nullable = nullable or "null" in kinds
        rest = [k for k in kinds if k != "null"]
        prop = {**prop, "type": rest[0] if len(rest) == 1 else None}
    common: dict[str, Any] = {
        "name": name, "description": str(prop.get("description") or prop.get("title") or name),
        "required": required, "has_default": "default" in prop, "default": prop.get("default"), "nullable": nullable,
        "parameter_of": {str(k): tuple(v if isinstance(v, list) else [v])
                         for k, v in (prop.get(PARAMETER_OF) or {}).items()},
    }
    return RequestField(**common, **_kind_of(prop, definitions))


def _kind_of(prop: JsonSchema, definitions: Mapping[str, JsonSchema]) -> dict[str, Any]:
    """The field's kind, and what goes with it: its choices, bounds, items."""
    if prop.get(CHOICES_FROM):
        return {"kind": FieldKind.CHOICE, "choices_from": str(prop[CHOICES_FROM])}
    if _choices(prop):
        return {"kind": FieldKind.CHOICE, "choices": _choices(prop)}
    kind = prop.get("type")
    if kind == "boolean":
        return {"kind": FieldKind.BOOLEAN}
    if kind in ("integer", "number"):
        return {"kind": FieldKind(kind), **_bounds(prop)}
    if kind == "string":
        return {"kind": FieldKind.TEXT}
    if kind == "array" and isinstance(prop.get("items"), Mapping):
        items = _resolved(prop["items"], definitions)
        lengths = {"min_items": prop.get("minItems"), "max_items": prop.get("maxItems")}
        if _choices(items):
            return {"kind": FieldKind.CHOICES, "choices": _choices(items), **lengths}
        if items.get("type") in ("integer", "number"):
            return {"kind": FieldKind.NUMBERS, "item_kind": FieldKind(items["type"]), **lengths, **_bounds(items)}
    return {"kind": FieldKind.JSON}


def _choices(schema: JsonSchema) -> tuple[Any, ...]:
    if isinstance(schema.get("enum"), list):
        return tuple(schema["enum"])
    if "const" in schema:
        return (schema["const"],)
    return ()


def _bounds(schema: JsonSchema) -> dict[str, Any]:
    integral = schema.get("type") == "integer"

    def bound(key: str) -> float | None:
        value = schema.get(key)
        if not isinstance(value, int | float) or isinstance(value, bool):
            return None
        return int(value) if integral and float(value).is_integer() else value

    return {"minimum": bound("minimum"), "maximum": bound("maximum"),
            "exclusive_minimum": bound("exclusiveMinimum"), "exclusive_maximum": bound("exclusiveMaximum")}

