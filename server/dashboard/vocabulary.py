"""The vocabulary the dashboard's scripts read: states (one source: :mod:`core.states`), the classes (one source:
:mod:`search_space.classes`), the search's concepts (one source: the registries of :mod:`search_space.concepts`)
and the submit form's fields (one source: the request model, through the app's OpenAPI document)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from core.request_fields import FieldKind, request_fields
from core.states import ACTIVE, FINISHED, PENDING, RANKED, CandidateStatus, SearchStatus, TFLiteStatus
from search_space.classes import ACCURACY_KEYS, CLASS_LABELS, CLASS_NAMES, CLASS_SHORT_LABELS
from search_space.concepts import ALL_STRATEGIES, FIDELITIES, OBJECTIVES, PRECISIONS
from search_space.registry import Parameter
from server.urls import API_PREFIX

SUBMIT_ROUTE = ("post", API_PREFIX + "/searches")

CLASS_COLOURS = ("#7f7f7f", "#2ca02c", "#d62728", "#1f77b4")
"""The plots' colour of each class, by id, then of their mean."""


def _parameters(parameters: tuple[Parameter, ...]) -> list[dict[str, str]]:
    return [{"name": p.name, "label": p.display} for p in parameters]


def concepts() -> dict[str, Any]:
    """Each strategy's name, title, parameters and whether it mutates (the registered ones, then the objectives'
    own, nsga2); each fidelity's parameters and whether it trains in rungs; each objective's title, parameters and
    whether it is multi-objective (it has a front); the precisions a final model's files are of (lists in
    registration order: the scripts find one by its name)."""
    return {
        "precisions": PRECISIONS.names(),
        "strategies": [{"name": s.name, "title": s.title, "mutates": s.mutates, "parameters": _parameters(s.parameters)}
                       for s in ALL_STRATEGIES],
        "objectives": [{"name": o.name, "title": o.title, "multi_objective": o.multi_objective,
                        "parameters": _parameters(o.parameters)} for o in OBJECTIVES],
        "fidelities": [{"name": f.name, "in_rungs": f.in_rungs, "parameters": _parameters(f.parameters)}
                       for f in FIDELITIES],
    }


def submit_fields(document: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The submit form's fields: every field of ``POST /searches`` in the OpenAPI ``document`` (the app's own, the
    one ``/openapi.json`` serves), in its order, with its kind, default, bounds, choices and description
    (:mod:`core.request_fields`; the scripts draw each by its kind)."""
    return [field.as_json() for field in request_fields(document, *SUBMIT_ROUTE)]


def vocabulary() -> dict[str, Any]:
    """Status values and the sets the pages group them by, and the search's concepts, as the scripts use them."""
    return {
        **concepts(),
        "search_statuses": [s.value for s in SearchStatus],
        "candidate_statuses": [s.value for s in CandidateStatus],
        "active": [s.value for s in ACTIVE],
        "finished": [s.value for s in FINISHED],
        "pending": [s.value for s in PENDING],
        "ranked": [s.value for s in RANKED],
        # by member name, e.g. ``candidate.rejected``, so no value is spelled twice
        "candidate": {status.name.lower(): status.value for status in CandidateStatus},
        "search": {status.name.lower(): status.value for status in SearchStatus},
        "tflite": {status.name.lower(): status.value for status in TFLiteStatus},
        "field_kinds": {kind.name.lower(): kind.value for kind in FieldKind},
        "classes": list(CLASS_NAMES),
        "class_names": CLASS_LABELS,
        "class_short_names": CLASS_SHORT_LABELS,
        "class_colours": dict(zip(ACCURACY_KEYS, CLASS_COLOURS, strict=True)),
    }


def script_json(value: Any) -> str:
    """``value`` as JSON safe inside an HTML ``<script type="application/json">`` element."""
    return json.dumps(value, separators=(",", ":")).replace("<", "\\u003c").replace(">", "\\u003e").replace(
        "&", "\\u0026")
