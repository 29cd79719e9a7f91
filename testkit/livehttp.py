"""A live HTTP server for tests and benchmarks: uvicorn in a thread, on a free port."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import httpx
import uvicorn
from fastapi import FastAPI

from core.ports import free_port
from testkit.waiting import wait_until


def wait_for(url: str, timeout_s: float = 20.0) -> None:
    """Poll ``url`` until it answers (any status)."""
    wait_until(lambda: httpx.get(url, timeout=1.0), f"nothing answers at {url}", timeout_s,
               retry_on=(httpx.TransportError,))


@contextmanager
def serve_in_thread(app: FastAPI) -> Iterator[str]:
    """Serve ``app`` on 127.0.0.1 until the block ends; yields the base URL."""
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{port}"
    try:
        wait_for(f"{base}/api/v1/health")
        yield base
    finally:
        server.should_exit = True
        thread.join(timeout=10)
