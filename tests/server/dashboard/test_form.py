"""The submit form's fields (:func:`server.dashboard.vocabulary.submit_fields`): every field of ``POST /searches``,
read from the OpenAPI document the app serves, with the API's defaults, bounds, choices and descriptions.

The page carries them in its vocabulary; ``searches.js`` draws each by its kind (the browser
tests submit through it).
"""

from __future__ import annotations

import json
import re
from typing import Any

from core.request_fields import FieldKind
from search_space.concepts import parameters
from server.dashboard.pages import render_page
from server.dashboard.vocabulary import submit_fields
from server.schemas.searches import SearchRequest
from tests.server.api.helpers import API
from tests.support.throwaway_request import THROWAWAY_DEFAULTS, throwaway_document

VOCABULARY = re.compile(r'<script type="application/json" id="affnas-vocabulary">(.*?)</script>', re.DOTALL)
MINIMAL = {"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1}
"""A value for each field the request requires."""


def words_of(html: str) -> dict[str, Any]:
    match = VOCABULARY.search(html)
    assert match, "the page has no vocabulary"
    words: dict[str, Any] = json.loads(match.group(1))
    return words


def form_fields(api_client: Any) -> dict[str, dict[str, Any]]:
    response = api_client.get("/")
    assert response.status_code == 200
    return {field["name"]: field for field in words_of(response.text)["submit_fields"]}


def test_the_searches_page_offers_every_field_of_the_documented_request(api_client):
    document = api_client.get("/openapi.json").json()
    request = document["components"]["schemas"]["SearchRequest"]
    words = words_of(api_client.get("/").text)
    assert [field["name"] for field in words["submit_fields"]] == list(request["properties"])
    assert words["submit_fields"] == submit_fields(document)
    assert [field["name"] for field in words["submit_fields"] if field["required"]] == request["required"]
    assert all(field["description"] for field in words["submit_fields"])
    assert words["field_kinds"] == {kind.name.lower(): kind.value for kind in FieldKind}
    assert "submit_fields" not in words_of(api_client.get("/signin").text)  # the form's page only


def test_the_forms_defaults_are_those_the_api_applies(api_client):
    fields = form_fields(api_client)
    assert {name for name, field in fields.items() if field["required"]} == set(MINIMAL)
    applied = SearchRequest(**MINIMAL).model_dump(mode="json")
    defaults = {name: field["default"] for name, field in fields.items() if field["has_default"]}
    assert defaults == {name: applied[name] for name in defaults}
    assert defaults["flops_multipliers"]  # a default_factory's default, documented by the model
    worked_out = {name for name, field in fields.items() if not field["has_default"] and not field["required"]}
    assert worked_out == {name for name, value in applied.items() if value is None}  # left to the server


def test_a_choice_is_the_registrys_or_listed_by_the_api_for_the_team(api_client):
    document = api_client.get("/openapi.json").json()
    fields = form_fields(api_client)
    for name, field in fields.items():
        if field["kind"] == FieldKind.CHOICE and field["choices_from"]:
            assert "get" in document["paths"][API + field["choices_from"]], name
            assert field["choices"] == []
    assert fields["dataset"]["choices_from"] == "/datasets"  # the team's own datasets too
    for owned in parameters():  # a strategy's or fidelity's parameter is offered with its owner
        owner = fields[owned.concept]
        assert owned.owner in owner["choices"]
        assert owned.owner in fields[owned.parameter.name]["parameter_of"][owned.concept]
        assert fields[owned.parameter.name]["bounds"] == f"{owned.parameter.minimum}–{owned.parameter.maximum:,}"


def test_a_field_added_to_the_request_model_is_a_field_of_the_form():
    """The form's fields of a request model with four throwaway fields: no change to the form's code."""
    fields = {field["name"]: field for field in submit_fields(throwaway_document())}
    assert list(fields)[-len(THROWAWAY_DEFAULTS):] == list(THROWAWAY_DEFAULTS)
    assert [fields[name]["kind"] for name in THROWAWAY_DEFAULTS] == [
        FieldKind.CHOICE, FieldKind.CHOICES, FieldKind.BOOLEAN, FieldKind.INTEGER]
    assert {name: fields[name]["default"] for name in THROWAWAY_DEFAULTS} == THROWAWAY_DEFAULTS
    assert fields["throwaway_choices"]["choices"] == ["sight", "sound", "touch"]
    assert fields["throwaway_count"]["bounds"] == "1–9"
    page = words_of(render_page("searches", {"submit_fields": list(fields.values())}))
    assert [field["name"] for field in page["submit_fields"]] == list(fields)
