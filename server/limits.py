"""A bound on every request's body: over ``max_bytes`` is a 413 in JSON, before the body is read or parsed.

A declared ``Content-Length`` over the limit is refused at once; a body sent without one
(chunked) is counted as it arrives and refused as soon as it passes the limit. A route
may have a limit of its own (``POST /datasets`` takes archives up to
``AFFNAS_MAX_UPLOAD_BYTES``), counted the same way.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class BodyTooLarge(Exception):
    """A body passed the limit while it was being read."""

    pass


def too_large_message(size: int | None, max_bytes: int, setting: str = "AFFNAS_MAX_REQUEST_BYTES") -> str:
    what = f"{size} bytes" if size is not None else "larger than that"
    return f"the request body is {what}; this server takes at most {max_bytes} bytes ({setting})"


class BodyLimit:
    """ASGI middleware: answers 413 ``{"detail": ...}`` to a request whose body is over ``max_bytes``.

    ``routes`` maps ``(method, path)`` to a route's own ``(max_bytes, setting name)``.
    """

    def __init__(self, app: ASGIApp, max_bytes: int, routes: Mapping[tuple[str, str], tuple[int, str]] | None = None
                 ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.routes = dict(routes or {})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        max_bytes, setting = self.routes.get((scope["method"], scope["path"].rstrip("/") or "/"),
                                             (self.max_bytes, "AFFNAS_MAX_REQUEST_BYTES"))
        declared = _content_length(scope)
        if declared is not None and declared > max_bytes:
            await _refuse(send, too_large_message(declared, max_bytes, setting))
            return
        received = 0
        started = False

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > max_bytes:
                    raise BodyTooLarge
            return message

        async def watching_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, counting_receive, watching_send)
        except BodyTooLarge:
            if started:
                raise
            await _refuse(send, too_large_message(None, max_bytes, setting))


def _content_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None
    return None


async def _refuse(send: Send, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})
