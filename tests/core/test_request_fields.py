""":mod:`core.request_fields`: the fields a form or a command line offers, read from a request body's JSON schema."""

from __future__ import annotations

from typing import Any

import pytest

from core.request_fields import CHOICES_FROM, PARAMETER_OF, FieldKind, RequestField, SchemaError, request_fields
from tests.support.throwaway_request import THROWAWAY_BOUNDS, THROWAWAY_DEFAULTS, throwaway_document

ROUTE = ("post", "/api/v1/things")


def document(properties: dict[str, Any], required: tuple[str, ...] = (), **schemas: Any) -> dict[str, Any]:
    """An OpenAPI document whose ``POST /api/v1/things`` takes an object of ``properties``."""
    body = {"type": "object", "properties": properties, "required": list(required)}
    return {"paths": {ROUTE[1]: {ROUTE[0]: {"requestBody": {"content": {"application/json": {
        "schema": {"$ref": "#/components/schemas/Thing"}}}}}}},
        "components": {"schemas": {"Thing": body, **schemas}}}


def one(prop: dict[str, Any], required: bool = False, **schemas: Any) -> RequestField:
    [field] = request_fields(document({"x": prop}, ("x",) if required else (), **schemas), *ROUTE)
    return field


@pytest.mark.parametrize(("prop", "kind"), [
    ({"type": "string", "enum": ["a", "b"]}, FieldKind.CHOICE),
    ({"const": "only"}, FieldKind.CHOICE),
    ({"type": "integer", "enum": [1, 2]}, FieldKind.CHOICE),
    ({"type": "array", "items": {"type": "string", "enum": ["a", "b"]}}, FieldKind.CHOICES),
    ({"type": "boolean"}, FieldKind.BOOLEAN),
    ({"type": "integer"}, FieldKind.INTEGER),
    ({"type": "number"}, FieldKind.NUMBER),
    ({"type": "array", "items": {"type": "number"}}, FieldKind.NUMBERS),
    ({"type": "string"}, FieldKind.TEXT),
    ({"type": "object", "properties": {}}, FieldKind.JSON),
    ({"type": "array", "items": {"type": "object"}}, FieldKind.JSON),
    ({"anyOf": [{"type": "integer"}, {"type": "string"}]}, FieldKind.JSON),
    ({}, FieldKind.JSON),
])
def test_each_shape_of_schema_is_a_kind_and_anything_else_is_json(prop, kind):
    assert one(prop).kind is kind


def test_a_reference_is_followed_and_its_own_keys_win():
    field = one({"$ref": "#/components/schemas/Precision", "default": "int8", "description": "the format"},
                Precision={"type": "string", "enum": ["int8", "fp32"], "title": "Precision"})
    assert (field.kind, field.choices, field.default, field.has_default, field.description) == (
        FieldKind.CHOICE, ("int8", "fp32"), "int8", True, "the format")
    wrapped = one({"allOf": [{"$ref": "#/components/schemas/Precision"}]},
                  Precision={"type": "string", "enum": ["int8", "fp32"]})
    assert wrapped.choices == ("int8", "fp32")
    listed = one({"type": "array", "items": {"$ref": "#/components/schemas/Precision"}, "default": ["fp32"]},
                 Precision={"type": "string", "enum": ["int8", "fp32"]})
    assert (listed.kind, listed.choices, listed.default) == (FieldKind.CHOICES, ("int8", "fp32"), ["fp32"])


def test_a_nullable_field_is_its_other_alternative():
    field = one({"anyOf": [{"type": "integer", "minimum": 2.0, "maximum": 8.0}, {"type": "null"}],
                 "description": "eta"})
    assert (field.kind, field.nullable, field.minimum, field.maximum, field.has_default) == (
        FieldKind.INTEGER, True, 2, 8, False)
    assert isinstance(field.minimum, int)  # FastAPI writes integer bounds as floats
    assert one({"type": ["boolean", "null"]}).nullable


@pytest.mark.parametrize(("prop", "bounds"), [
    ({"type": "integer", "minimum": 1, "maximum": 1000}, "1–1,000"),
    ({"type": "number", "exclusiveMinimum": 0, "maximum": 10.0}, "> 0 and ≤ 10"),
    ({"type": "integer", "minimum": 1}, "≥ 1"),
    ({"type": "number", "exclusiveMaximum": 1}, "< 1"),
    ({"type": "integer"}, ""),
    ({"type": "array", "items": {"type": "number", "minimum": 0.25, "maximum": 6.0}}, "0.25–6"),
])
def test_bounds_are_spelled_as_the_schema_gives_them(prop, bounds):
    assert one(prop).bounds == bounds


def test_the_extensions_name_where_choices_come_from_and_whose_parameter_a_field_is():
    listed = one({"type": "string", "enum": ["public"], CHOICES_FROM: "/datasets"}, required=True)
    assert (listed.kind, listed.choices_from, listed.choices, listed.required) == (
        FieldKind.CHOICE, "/datasets", (), True)
    owned = one({"type": "integer", PARAMETER_OF: {"strategy": ["aging"]}})
    assert owned.parameter_of == {"strategy": ("aging",)}
    assert owned.as_json()["parameter_of"] == {"strategy": ["aging"]}


def test_fields_keep_the_schemas_order_and_its_required_ones():
    fields = request_fields(document({"b": {"type": "integer"}, "a": {"type": "string"}}, ("a",)), *ROUTE)
    assert [(f.name, f.required) for f in fields] == [("b", False), ("a", True)]


@pytest.mark.parametrize("broken", [
    {},
    {"paths": {ROUTE[1]: {"get": {}}}},
    {"paths": {ROUTE[1]: {ROUTE[0]: {"requestBody": {"content": {"text/plain": {}}}}}}},
])
def test_a_document_without_the_routes_json_body_is_a_schema_error(broken):
    with pytest.raises(SchemaError, match="no JSON body of POST /api/v1/things"):
        request_fields(broken, *ROUTE)


def test_a_reference_the_document_does_not_define_is_a_schema_error():
    with pytest.raises(SchemaError, match="#/components/schemas/Nowhere"):
        one({"$ref": "#/components/schemas/Nowhere"})


def test_a_field_added_to_the_request_model_is_derived_with_its_default_bounds_and_choices():
    """The four throwaway fields of tests.support.throwaway_request, read from a FastAPI app's document."""
    fields = {f.name: f for f in request_fields(throwaway_document(), "post", "/api/v1/searches")}
    choice, choices, flag, count = (fields[name] for name in THROWAWAY_DEFAULTS)
    assert (choice.kind, choice.choices) == (FieldKind.CHOICE, ("plain", "spicy"))
    assert (choices.kind, choices.choices, choices.min_items) == (FieldKind.CHOICES, ("sight", "sound", "touch"), 1)
    assert flag.kind is FieldKind.BOOLEAN
    assert (count.kind, count.minimum, count.maximum) == (FieldKind.INTEGER, *THROWAWAY_BOUNDS)
    assert {f.name: f.default for f in (choice, choices, flag, count)} == THROWAWAY_DEFAULTS  # a factory's too
    assert all(f.has_default and not f.required and f.description.startswith("A throwaway")
               for f in (choice, choices, flag, count))
