"""The state vocabulary the dashboard's scripts read (one source: :mod:`core.states`)."""

from __future__ import annotations

import json
from typing import Any

from core.states import ACTIVE, FINISHED, PENDING, RANKED, CandidateStatus, SearchStatus, TFLiteStatus


def vocabulary() -> dict[str, Any]:
    """Status values and the sets the pages group them by, as the scripts use them."""
    return {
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
        "classes": ["background", "grasp", "dont_grasp"],
        "class_names": {"background": "background", "grasp": "grasp", "dont_grasp": "don't grasp"},
    }


def script_json(value: Any) -> str:
    """``value`` as JSON safe inside an HTML ``<script type="application/json">`` element."""
    return json.dumps(value, separators=(",", ":")).replace("<", "\\u003c").replace(">", "\\u003e").replace(
        "&", "\\u0026")
