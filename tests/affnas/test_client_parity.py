"""The client's response types (affnas/client.py) agree with the server's OpenAPI document.

The client declares, as TypedDicts, the part of each answer its commands read, and validates
every answer against them; the server's models are the source. Every field a client type
declares must exist in the route's response schema, with a compatible type, required there
if the client requires it, and not nullable there unless the client allows ``None``. The
document is the one the app serves (``create_app(...).openapi()``), not the schema modules.
"""

from __future__ import annotations

import types
import typing
from pathlib import Path
from typing import Any, NotRequired, Required, get_args, get_origin

import pytest
from typing_extensions import TypedDict, get_type_hints, is_typeddict  # as affnas.client (pydantic needs it on 3.11)

from affnas.client import Accuracy, Search

API = "/api/v1"
ROUTES: list[tuple[str, str, str, type]] = [
    ("post", "/searches", "201", Search),
    ("get", "/searches/{search_id}", "200", Search),
    ("post", "/searches/{search_id}/cancel", "200", Search),
]
"""(method, path, success status, the client type the answer is validated against): every route the client parses."""
SCALARS: dict[type, set[str]] = {int: {"integer"}, float: {"number", "integer"}, str: {"string"}, bool: {"boolean"}}


@pytest.fixture(scope="module")
def document(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from core.settings import Settings
    from server.main import create_app

    data_dir: Path = tmp_path_factory.mktemp("openapi")
    app = create_app(Settings(data_dir=data_dir, database_url=f"sqlite:///{data_dir / 'affnas.db'}"))
    return app.openapi()


class Checker:
    """Compares client types with schemas of ``document``, collecting one line per disagreement."""

    def __init__(self, document: dict[str, Any]) -> None:
        self.schemas: dict[str, Any] = document["components"]["schemas"]
        self.problems: list[str] = []

    def deref(self, schema: dict[str, Any]) -> tuple[dict[str, Any], str]:
        name = ""
        while "$ref" in schema:
            name = schema["$ref"].rsplit("/", 1)[-1]
            schema = self.schemas[name]
        if "allOf" in schema and len(schema["allOf"]) == 1:
            return self.deref(schema["allOf"][0])
        return schema, name

    def alternatives(self, schema: dict[str, Any]) -> tuple[list[tuple[dict[str, Any], str]], bool]:
        """The non-null schemas a value may match, and whether null is allowed."""
        schema, name = self.deref(schema)
        options = schema.get("anyOf") or schema.get("oneOf")
        if options is None:
            kinds = schema.get("type")
            if isinstance(kinds, list):  # {"type": ["integer", "null"]}
                return [({**schema, "type": k}, name) for k in kinds if k != "null"], "null" in kinds
            return [(schema, name)], kinds == "null"
        found = [self.deref(o) for o in options]
        return [(s, n) for s, n in found if s.get("type") != "null"], any(s.get("type") == "null" for s, _ in found)

    def typed_dict(self, client: type, schema: dict[str, Any], where: str, name: str = "") -> None:
        schema, ref = self.deref(schema)
        name = ref or name or "its schema"
        properties = schema.get("properties")
        if not isinstance(properties, dict):
            self.problems.append(f"{where}: the client's {client.__name__} is an object, the schema {name} is not")
            return
        required = set(schema.get("required", []))
        for field, hint in get_type_hints(client, include_extras=True).items():
            at = f"{where}.{field}"
            if field not in properties:
                self.problems.append(f"{at}: declared by the client's {client.__name__}, absent from {name}")
                continue
            # __required_keys__ misses a NotRequired spelled as a string (postponed annotations on 3.11)
            optional = get_origin(hint) is NotRequired or field not in client.__required_keys__  # type: ignore[attr-defined]
            if get_origin(hint) in (NotRequired, Required):
                [hint] = get_args(hint)
            if not optional and field not in required:
                self.problems.append(f"{at}: required by the client's {client.__name__}, optional in {name}")
            self.value(hint, properties[field], at)

    def value(self, hint: Any, schema: dict[str, Any], where: str) -> None:
        if hint is Any:
            return
        options, nullable = self.alternatives(schema)
        args = get_args(hint)
        if get_origin(hint) in (typing.Union, types.UnionType):
            allows_none = type(None) in args
            [hint] = [a for a in args if a is not type(None)]
        else:
            allows_none = False
        if nullable and not allows_none:
            self.problems.append(f"{where}: the schema allows null, the client's type {hint} does not")
        for option, name in options:
            self.one(hint, option, name, where)

    def one(self, hint: Any, schema: dict[str, Any], name: str, where: str) -> None:
        kind = schema.get("type")
        origin = get_origin(hint)
        if is_typeddict(hint):
            self.typed_dict(hint, schema, where, name)
        elif hint in SCALARS:
            if kind not in SCALARS[hint]:
                self.problems.append(f"{where}: the client says {hint.__name__}, the schema {name or kind!r} is {kind}")
        elif origin is list:
            if kind != "array":
                self.problems.append(f"{where}: the client says a list, the schema is {kind}")
            else:
                self.value(get_args(hint)[0], schema.get("items", {}), f"{where}[]")
        elif origin is dict:
            if kind != "object":
                self.problems.append(f"{where}: the client says a dict, the schema is {kind}")
                return
            item = get_args(hint)[1]
            extra = schema.get("additionalProperties")
            if isinstance(extra, dict):
                self.value(item, extra, f"{where}[*]")
            for key, prop in (schema.get("properties") or {}).items():
                self.value(item, prop, f"{where}.{key}")
        else:
            self.problems.append(f"{where}: the client's type {hint} is not one this test knows how to compare")


def response_schema(document: dict[str, Any], method: str, path: str, status: str) -> dict[str, Any]:
    responses = document["paths"][API + path][method]["responses"]
    assert status in responses, f"{method.upper()} {path} has no {status} answer: {sorted(responses)}"
    return dict(responses[status]["content"]["application/json"]["schema"])


@pytest.mark.parametrize(("method", "path", "status", "client"), ROUTES,
                         ids=[f"{m} {p}" for m, p, _, _ in ROUTES])
def test_the_client_types_match_the_openapi_document(document, method, path, status, client):
    checker = Checker(document)
    checker.typed_dict(client, response_schema(document, method, path, status), client.__name__)
    assert not checker.problems, "\n".join(checker.problems)


class BrokenProgress(TypedDict):
    children_done: str  # the schema: an integer


class Broken(TypedDict):
    """A client type that disagrees with SearchOut in four ways."""

    id: int
    status_reason: str  # the schema: nullable
    no_such_field: int
    progress: BrokenProgress
    val_accuracy: Accuracy  # not a field of a search


def test_the_check_names_the_field_that_disagrees(document):
    checker = Checker(document)
    checker.typed_dict(Broken, response_schema(document, "get", "/searches/{search_id}", "200"), "Broken")
    problems = "\n".join(checker.problems)
    assert len(checker.problems) == 4, problems
    assert "Broken.status_reason: the schema allows null" in problems
    assert "Broken.no_such_field: declared by the client's Broken, absent from SearchOut" in problems
    assert "Broken.progress.children_done: the client says str" in problems
    assert "Broken.val_accuracy: declared by the client's Broken, absent from SearchOut" in problems
