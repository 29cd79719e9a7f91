"""A tiny HTTP server on loopback that answers every GET with the same tar: a stand-in for a tampering API.

The worker's fetch talks to it as to the real route (status 200, ``application/x-tar``, the
byte count header); what it serves is whatever the test built, e.g. a tar of files that are
not the snapshot asked for, or one with a member named ``../escape``.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from core.datasets.transfer import BYTES_HEADER, MEDIA_TYPE


@dataclass
class TarServer:
    url: str
    requests: list[tuple[str, str | None]] = field(default_factory=list)
    """``(path, Authorization header)`` of every request, in order."""


@contextmanager
def serving_tar(body: bytes, content_bytes: int) -> Iterator[TarServer]:
    """Serve ``body`` (declaring ``content_bytes`` of file content) until the block ends."""
    served: TarServer

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            served.requests.append((self.path, self.headers.get("Authorization")))
            self.send_response(200)
            self.send_header("Content-Type", MEDIA_TYPE)
            self.send_header("Content-Length", str(len(body)))
            self.send_header(BYTES_HEADER, str(content_bytes))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    served = TarServer(f"http://127.0.0.1:{server.server_address[1]}")
    thread = threading.Thread(target=server.serve_forever, name="tarserver", daemon=True)
    thread.start()
    try:
        yield served
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)
