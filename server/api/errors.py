"""Error answers, all JSON: a 422 in FastAPI's validation shape, every other error as ``{"detail": "message"}``.

:func:`install_error_handlers` makes that hold for every error the app can answer: bodies
that are not UTF-8 JSON (422, not a bare 400), bodies over the size limit (413), and
anything unexpected (500 without a traceback; the server logs it). A 422 never echoes
more than a short prefix of the input that was refused, nor a value JSON cannot carry.
"""

from __future__ import annotations

import json
import logging
import re
from typing import Any

from fastapi import FastAPI, HTTPException, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from core.orchestrator import is_outage
from server.limits import BodyTooLarge, too_large_message
from server.schemas.common import ErrorOut

log = logging.getLogger(__name__)

MAX_ECHO_CHARS = 120
"""A 422 echoes at most this many characters of a refused input (then ``…``)."""
MAX_MESSAGE_CHARS = 400
MAX_ERRORS = 20
"""A 422 lists at most this many errors (then one that says how many were left out)."""


def error_response(description: str, example: str) -> dict[str, Any]:
    return {"model": ErrorOut, "description": description,
            "content": {"application/json": {"example": {"detail": example}}}}


AUTH_RESPONSES: dict[int | str, dict[str, Any]] = {
    # every route with a key reads the database, so each can also answer 503
    401: error_response("Missing, invalid or revoked API key", "invalid or revoked API key"),
    503: error_response("The database or the queue is unreachable (try again; see Retry-After)",
                         "the database or the queue is unreachable; try again shortly"),
}
NOT_FOUND_RESPONSE: dict[int | str, dict[str, Any]] = {
    404: error_response("No such resource for this team", "search 7 not found"),
}
CONFLICT_RESPONSE: dict[int | str, dict[str, Any]] = {
    409: error_response("The search has already finished", "search 7 has already finished (succeeded)"),
}
TOO_LARGE_RESPONSE: dict[int | str, dict[str, Any]] = {
    413: error_response("The request body is over the server's limit", too_large_message(70000, 65536)),
}


def invalid(loc: tuple[str | int, ...], message: str, value: Any = None) -> RequestValidationError:
    """A 422 naming the field at ``loc`` (e.g. ``("body", "dataset")``), shaped like FastAPI's own."""
    return RequestValidationError([{"type": "value_error", "loc": loc, "msg": message, "input": value}])


def invalid_many(errors: list[tuple[tuple[str | int, ...], str]]) -> RequestValidationError:
    """A 422 with one error per ``(loc, message)``."""
    return RequestValidationError([{"type": "value_error", "loc": loc, "msg": msg} for loc, msg in errors])


def not_found(message: str) -> HTTPException:
    return HTTPException(status.HTTP_404_NOT_FOUND, detail=message)


def conflict(message: str) -> HTTPException:
    return HTTPException(status.HTTP_409_CONFLICT, detail=message)


# -- handlers ----------------------------------------------------------------------------------
def _short(value: Any) -> Any:
    """``value`` if it is small and JSON can carry it, else a short text of it."""
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        text = repr(value)
        return text if len(text) <= MAX_ECHO_CHARS else text[:MAX_ECHO_CHARS] + "…"
    return value if len(text) <= MAX_ECHO_CHARS else text[:MAX_ECHO_CHARS] + "…"


def _clean_error(error: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"type": str(error.get("type", "value_error")),
                           "loc": [part if isinstance(part, int) else str(part)[:MAX_ECHO_CHARS]
                                   for part in error.get("loc", ())],
                           "msg": str(error.get("msg", ""))[:MAX_MESSAGE_CHARS]}
    if "input" in error:
        out["input"] = _short(error["input"])
    if error.get("ctx"):
        out["ctx"] = {str(k): _short(v if isinstance(v, (int, float, str, bool)) or v is None else str(v))
                      for k, v in error["ctx"].items()}
    return out


def validation_errors(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """FastAPI's validation errors, bounded and JSON-safe (see :data:`MAX_ECHO_CHARS`, :data:`MAX_ERRORS`)."""
    cleaned = [_clean_error(e) for e in errors[:MAX_ERRORS]]
    if len(errors) > MAX_ERRORS:
        cleaned.append({"type": "too_many_errors", "loc": [],
                        "msg": f"{len(errors) - MAX_ERRORS} more errors were left out"})
    return cleaned


async def _on_validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    return JSONResponse({"detail": validation_errors(list(exc.errors()))}, status_code=422)


_UNPARSEABLE = (UnicodeDecodeError, RecursionError, ValueError)


async def _on_http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    cause = exc.__cause__
    if exc.status_code == status.HTTP_400_BAD_REQUEST and isinstance(cause, BodyTooLarge):
        max_bytes = int(request.app.state.settings.max_request_bytes)
        return JSONResponse({"detail": too_large_message(None, max_bytes)}, status_code=413)
    if exc.status_code == status.HTTP_400_BAD_REQUEST and isinstance(cause, _UNPARSEABLE):
        reason = ("is not valid UTF-8" if isinstance(cause, UnicodeDecodeError)
                  else "nests too deeply" if isinstance(cause, RecursionError) else "is not valid JSON")
        error = {"type": "json_invalid", "loc": ["body"], "msg": f"the request body {reason}"}
        return JSONResponse({"detail": [error]}, status_code=422)
    headers = dict(exc.headers or {})
    if exc.status_code == status.HTTP_405_METHOD_NOT_ALLOWED and (allowed := _allowed_methods(request)):
        headers["Allow"] = ", ".join(allowed)  # else (a dashboard page): Starlette's, from its one route
    return JSONResponse({"detail": exc.detail}, status_code=exc.status_code, headers=headers or None)


def _allowed_methods(request: Request) -> list[str]:
    """The methods the OpenAPI document gives the request's path (Starlette would name only one route's).

    Of the paths that match, the one with the fewest parameters is the request's
    (``/devices/calibrate``, not ``/devices/{name}``).
    """
    matches: list[tuple[int, list[str]]] = []
    for template, operations in request.app.openapi()["paths"].items():
        pattern = "/".join("[^/]+" if part.startswith("{") else re.escape(part) for part in template.split("/"))
        if re.fullmatch(pattern, request.url.path):
            matches.append((template.count("{"), sorted(method.upper() for method in operations)))
    return min(matches)[1] if matches else []


async def _on_unexpected_error(request: Request, exc: Exception) -> JSONResponse:
    if is_outage(exc):
        log.warning("%s %s: a service is unreachable (%s)", request.method, request.url.path, exc)
        return JSONResponse({"detail": "the database or the queue is unreachable; try again shortly"},
                            status_code=503, headers={"Retry-After": "5"})
    log.exception("%s %s failed", request.method, request.url.path, exc_info=exc)
    return JSONResponse({"detail": "internal error: the server could not answer this request (it was logged)"},
                        status_code=500)


def install_error_handlers(app: FastAPI) -> None:
    """Every error of ``app`` answered as JSON of one of the two documented shapes."""
    app.add_exception_handler(RequestValidationError, _on_validation_error)
    app.add_exception_handler(StarletteHTTPException, _on_http_error)
    app.add_exception_handler(Exception, _on_unexpected_error)
