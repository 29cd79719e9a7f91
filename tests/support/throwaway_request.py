"""A search request with four throwaway fields, one of each kind a new field may be, and a stand-in API that takes it.

The submit form and ``affnas submit`` derive their fields from the OpenAPI document; these
prove that a field added to the request model is offered with no change to either:
``throwaway_choice`` (an enum, documented through a ``$ref`` as a ``StrEnum`` is),
``throwaway_choices`` (a list of an enum, its default a ``default_factory``), ``throwaway_flag``
(a boolean) and ``throwaway_count`` (a bounded integer). They are none of the API's.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, Literal

from fastapi import FastAPI
from pydantic import Field, create_model

from server.schemas.searches import SearchRequest
from server.urls import API_PREFIX


class ThrowawayChoice(StrEnum):
    PLAIN = "plain"
    SPICY = "spicy"


ThrowawayItem = Literal["sight", "sound", "touch"]

THROWAWAY_DEFAULTS: dict[str, Any] = {"throwaway_choice": "plain", "throwaway_choices": ["sight", "sound"],
                                      "throwaway_flag": False, "throwaway_count": 3}
THROWAWAY_BOUNDS = (1, 9)
"""Of ``throwaway_count``."""

ThrowawayRequest: Any = create_model(
    "ThrowawayRequest", __base__=SearchRequest,
    throwaway_choice=(ThrowawayChoice, Field(ThrowawayChoice.PLAIN, description="A throwaway enum")),
    throwaway_choices=(list[ThrowawayItem], Field(default_factory=lambda: ["sight", "sound"], min_length=1,
                                                  description="A throwaway list of an enum")),
    throwaway_flag=(bool, Field(False, strict=True, description="A throwaway boolean")),
    throwaway_count=(int, Field(3, ge=THROWAWAY_BOUNDS[0], le=THROWAWAY_BOUNDS[1], strict=True,
                                description="A throwaway bounded integer")),
)


def throwaway_api(received: list[dict[str, Any]]) -> FastAPI:
    """A stand-in of the API whose ``POST /searches`` takes :data:`ThrowawayRequest` (validated as the API validates
    its own: a refused value is a 422 of FastAPI's shape), appends each body it accepts to ``received`` and answers
    with a queued search of the fields the command-line client reads."""
    app = FastAPI()

    @app.get(API_PREFIX + "/health")
    def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.post(API_PREFIX + "/searches", status_code=201)
    def submit(body: ThrowawayRequest) -> dict[str, Any]:  # type: ignore[valid-type]
        values = body.model_dump(mode="json")
        received.append(values)
        return {"id": len(received), "status": "queued", "status_reason": None, "base_flops": 1,
                "progress": {"children_done": 0, "children_planned": 1, "finals_done": 0, "finals_planned": 1},
                "runs": [], **{k: values[k] for k in ("dataset", "device", "flops_multipliers", "generations",
                                                      "children", "epochs", "seed", "precision",
                                                      "constraints")}}

    return app


def throwaway_document() -> dict[str, Any]:
    """The OpenAPI document of :func:`throwaway_api`."""
    return throwaway_api([]).openapi()
