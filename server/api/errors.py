"""Error answers: 422 in FastAPI's validation shape, the rest as ``{"detail": "message"}``."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException, status
from fastapi.exceptions import RequestValidationError

NOT_FOUND_RESPONSE: dict[int | str, dict[str, Any]] = {
    404: {"description": "No such resource for this team", "content": {"application/json": {"example": {
        "detail": "search 7 not found"}}}},
}
AUTH_RESPONSES: dict[int | str, dict[str, Any]] = {
    401: {"description": "Missing, invalid or revoked API key", "content": {"application/json": {"example": {
        "detail": "invalid or revoked API key"}}}},
}


def invalid(loc: tuple[str | int, ...], message: str, value: Any = None) -> RequestValidationError:
    """A 422 naming the field at ``loc`` (e.g. ``("body", "dataset")``), shaped like FastAPI's own."""
    return RequestValidationError([{"type": "value_error", "loc": loc, "msg": message, "input": value}])


def not_found(message: str) -> HTTPException:
    return HTTPException(status.HTTP_404_NOT_FOUND, detail=message)


def conflict(message: str) -> HTTPException:
    return HTTPException(status.HTTP_409_CONFLICT, detail=message)
