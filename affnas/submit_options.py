"""``affnas submit``'s options, derived from the server's OpenAPI document: one option per field of ``POST /searches``.

Each field's flag, type, metavar and help come from :func:`core.request_fields.request_fields` on the
server's own document (its defaults, bounds and choices), so the client offers what that server accepts
and no copy of its rules; the server checks the values.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from typing import Any

from affnas.client import API_PREFIX, OPENAPI_PATH, ServerError, openapi_document
from affnas.client_arguments import number, numbers, server_options
from core.request_fields import FieldKind, RequestField, SchemaError, request_fields
from search_space.registry import spoken

SUBMIT_ROUTE = ("post", API_PREFIX + "/searches")
"""The request ``affnas submit`` sends; its options are the fields of this route's body in the server's document."""
FLAG_SPELLINGS: dict[str, tuple[str, ...]] = {"flops_multipliers": ("--multipliers", "--flops-multipliers")}
"""Request fields whose option is not ``--`` and the name with dashes (``--multipliers``, as it always was)."""
SERVER_FLAGS = frozenset({"-h", "--help", "--url", "--key"})
SUBMIT_DESCRIPTION = (
    "Submit a search (POST /searches). The options are the fields of the request as the server at --url "
    "describes them in its OpenAPI document (GET /openapi.json), with its defaults, bounds and choices; "
    "options left out take the server's defaults, and a value the server refuses is named with its own message "
    "(exit status 2).")


def flags_of(field: RequestField) -> tuple[str, ...]:
    """``--children``, ``--base-flops``, ``--multipliers``/``--flops-multipliers``: the options that set ``field``."""
    flags = FLAG_SPELLINGS.get(field.name, ("--" + field.name.replace("_", "-"),))
    return tuple(f"--field-{flag[2:]}" if flag in SERVER_FLAGS else flag for flag in flags)


def _dest(field: RequestField) -> str:
    return "field:" + field.name  # apart from the server's options, whatever the field is called


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return ",".join(_text(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return json.dumps(value) if isinstance(value, dict) else str(value)


def _one_of(field: RequestField) -> Callable[[str], Any]:
    """The choice whose text is ``text`` (a choice may be a number); else the text, for the server to refuse."""
    def choice(text: str) -> Any:
        return next((c for c in field.choices if _text(c) == text.strip()), text.strip())
    return choice


def _json(text: str) -> Any:
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({getattr(exc, 'msg', exc)})") from None


def _value_type(field: RequestField) -> Callable[[str], Any]:
    """How the option's text becomes the field's JSON value (its bounds and choices are the server's to check)."""
    kind = field.kind
    if kind is FieldKind.CHOICE:
        return _one_of(field)
    if kind is FieldKind.CHOICES:
        one = _one_of(field)
        return lambda text: [one(part) for part in text.split(",") if part.strip()]
    if kind in (FieldKind.INTEGER, FieldKind.NUMBER):
        return lambda text: number(text, kind is FieldKind.INTEGER)
    if kind is FieldKind.NUMBERS:
        return lambda text: numbers(text, field.item_kind is FieldKind.INTEGER)
    if kind is FieldKind.JSON:
        return _json
    return str


def _metavar(field: RequestField) -> str:
    choices = "{" + ",".join(_text(c) for c in field.choices) + "}"
    return {FieldKind.CHOICE: choices if field.choices else "NAME", FieldKind.CHOICES: f"{choices}[,...]",
            FieldKind.INTEGER: "N", FieldKind.NUMBER: "X", FieldKind.NUMBERS: "X[,X...]" if field.item_kind
            is FieldKind.NUMBER else "N[,N...]", FieldKind.JSON: "JSON"}.get(field.kind, "TEXT")


def _help(field: RequestField, fields: Sequence[RequestField]) -> str:
    """The field's description, and what the document says of it: required, bounds, default, owners."""
    notes = ["required"] if field.required else []
    if field.bounds:
        notes.append(("each " if field.kind is FieldKind.NUMBERS else "") + field.bounds)
    if field.has_default and field.default is not None:
        notes.append(f"default: {_text(field.default)}")
    by_name = {f.name: f for f in fields}
    owners = [f"{flags_of(by_name[name])[0] if name in by_name else name} {_text(v)}"
              for name, values in field.parameter_of.items() for v in values]
    if owners:  # offered while any one of them is chosen
        notes.append("with " + spoken(owners))
    text = field.description + (f" [{'; '.join(notes)}]" if notes else "")
    return text.replace("%", "%%")


def submit_parser(fields: Sequence[RequestField]) -> argparse.ArgumentParser:
    """``affnas submit``'s whole parser: the server's options and one option per request field of ``fields``."""
    parser = argparse.ArgumentParser(prog="affnas submit", parents=[server_options()], allow_abbrev=False,
                                     description=SUBMIT_DESCRIPTION)
    group = parser.add_argument_group("the search (the fields of POST /searches, as the server describes them)")
    for field in fields:
        options: dict[str, Any] = {"dest": _dest(field), "default": None, "help": _help(field, fields)}
        if field.kind is FieldKind.BOOLEAN:
            group.add_argument(*flags_of(field), action=argparse.BooleanOptionalAction, **options)
        else:
            group.add_argument(*flags_of(field), type=_value_type(field), metavar=_metavar(field), **options)
    return parser


def submit_body(fields: Sequence[RequestField], options: argparse.Namespace) -> dict[str, Any]:
    """The request body: the options given, under the API's names (the rest is the server's to default)."""
    values = {field.name: getattr(options, _dest(field)) for field in fields}
    return {name: value for name, value in values.items() if value is not None}


def search_fields(url: str) -> list[RequestField]:
    """The fields of ``POST /searches`` as the server at ``url`` describes them."""
    document = openapi_document(url)
    try:
        return request_fields(document, *SUBMIT_ROUTE)
    except SchemaError as exc:
        raise ServerError(f"{url.rstrip('/')}{OPENAPI_PATH}: {exc} (is this an affnas server of this version?)"
                          ) from None


def with_flags(message: str, fields: Sequence[RequestField]) -> str:
    """A refused field's line, with the option that sets it: ``epochs: Field required (--epochs)``."""
    flags = {field.name: flags_of(field)[0] for field in fields}
    lines = []
    for line in message.split("\n"):
        name = line.strip().split(":", 1)[0].split(".", 1)[0]
        lines.append(f"{line} ({flags[name]})" if line.startswith("  ") and name in flags else line)
    return "\n".join(lines)
