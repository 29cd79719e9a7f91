"""What a generation records of its predictor (:attr:`core.db.models.Generation.predictor`) and how it reads.

A ranked generation: ``{"model", "fitted_on", "ranked_by", "proposed", "trained", "explored",
"explored_slots", "seen_slots"}``; a fallback: ``{"model": null, "fallback": <reason>,
"fitted_on", "proposed", "trained", "explored": 0}``, the strategy's own proposals trained.
``seen_slots`` are the trained children whose network the predictor had been fitted on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

BY_ACCURACY = "predicted accuracy"
BY_FRONT = "pareto rank of predicted error, latency and arena"


def ranked_record(model: str, fitted_on: int, ranked_by: str, proposed: int, trained: int,
                  explored_slots: Sequence[int], seen_slots: Sequence[int]) -> dict[str, Any]:
    """The record of a generation whose children the predictor chose."""
    return {"model": model, "fitted_on": fitted_on, "ranked_by": ranked_by, "proposed": proposed,
            "trained": trained, "explored": len(explored_slots), "explored_slots": list(explored_slots),
            "seen_slots": list(seen_slots), "fallback": None}


def fallback_record(reason: str, fitted_on: int, trained: int) -> dict[str, Any]:
    """The record of a generation whose predictor could not rank: the strategy's ``trained`` own proposals."""
    return {"model": None, "fitted_on": fitted_on, "ranked_by": None, "proposed": trained, "trained": trained,
            "explored": 0, "explored_slots": [], "seen_slots": [], "fallback": reason}


def describe(record: dict[str, Any]) -> str:
    """One sentence on what the predictor did (the API's ``summary``)."""
    if record.get("fallback"):
        return f"predictor: {record['fallback']}; the strategy's own proposals were trained"
    exploited = int(record["trained"]) - int(record["explored"])
    explored = f" and {record['explored']} drawn at random from the rest" if record["explored"] else ""
    return (f"predictor: {record['model']} fitted on {record['fitted_on']} distinct trained networks ranked "
            f"{record['proposed']} proposals by {record['ranked_by']}; trained the {exploited} ranked best{explored}")
