"""What the dashboard's scripts read: the states (:mod:`core.states`) and the classes (:mod:`search_space.classes`)."""

from __future__ import annotations

import json
from typing import Any

from core.states import ACTIVE, FINISHED, PENDING, RANKED, CandidateStatus, SearchStatus
from search_space.classes import ACCURACY_KEYS, CLASS_LABELS, CLASS_NAMES, CLASS_SHORT_LABELS

CLASS_COLOURS = ("#7f7f7f", "#2ca02c", "#d62728", "#1f77b4")
"""The plots' colour of each class, by id, then of their mean."""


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
        "classes": list(CLASS_NAMES),
        "class_names": CLASS_LABELS,
        "class_short_names": CLASS_SHORT_LABELS,
        "class_colours": dict(zip(ACCURACY_KEYS, CLASS_COLOURS, strict=True)),
    }


def script_json(value: Any) -> str:
    """``value`` as JSON safe inside an HTML ``<script type="application/json">`` element."""
    return json.dumps(value, separators=(",", ":")).replace("<", "\\u003c").replace(">", "\\u003e").replace(
        "&", "\\u0026")
