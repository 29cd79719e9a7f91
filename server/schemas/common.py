"""What every API body shares: frozen answers, strict requests, pages, errors and the genome's schema."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any, Generic, TypeVar, cast

from pydantic import BaseModel, ConfigDict, Field, GetJsonSchemaHandler, TypeAdapter
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import core_schema, to_jsonable_python

from search_space.genome import Genome

FLOPS_TEXT = "Flops (2 × MAC of every convolution)"
T = TypeVar("T")


class Out(BaseModel):
    model_config = ConfigDict(frozen=True)


class _DocumentedAsGenome:
    """Annotation: documents a field as :class:`search_space.genome.Genome` (and its ``Block``s) in OpenAPI.

    A stored genome is handed through as the JSON it was stored as: it was validated when
    its candidate was created, and building a ``Genome`` for every candidate of a page would
    cost milliseconds per answer for nothing.
    """

    _GENOME = TypeAdapter(Genome).core_schema
    _REFERENCE = core_schema.definitions_schema(core_schema.definition_reference_schema(_GENOME["ref"]), [_GENOME])

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return handler(self._REFERENCE)


GenomeJSON = Annotated[dict[str, Any], _DocumentedAsGenome()]
"""A genome in its JSON form (CONTRACT §1), documented as the ``Genome`` schema."""


def document_factory_defaults(schema: dict[str, Any], model: type[BaseModel]) -> None:
    """A request model's ``json_schema_extra``: the default of each field with a ``default_factory`` written into its
    schema (pydantic leaves it out), so that the OpenAPI document states every default the API applies, and the
    forms derived from it (:mod:`core.request_fields`) show it."""
    properties = schema.get("properties", {})
    for name, info in model.model_fields.items():
        key = info.alias or name
        if info.default_factory is not None and not info.default_factory_takes_validated_data and key in properties:
            factory = cast(Callable[[], Any], info.default_factory)  # it takes no data: checked above
            properties[key].setdefault("default", to_jsonable_python(factory()))


class StrictIn(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Page(Out, Generic[T]):
    items: list[T] = Field(description="This page's items")
    total: int = Field(description="Items matching the query, over all pages")
    limit: int = Field(description="Page size asked for")
    offset: int = Field(description="Items skipped before this page")


class Progress(Out):
    epoch: int = Field(description="Epochs completed so far")
    loss: float | None = Field(description="Training loss of the last epoch (cross-entropy)")


class ErrorOut(Out):
    detail: str = Field(description="What is wrong")
