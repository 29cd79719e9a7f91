"""Free TCP ports on the local host: the demo's, and (through ``testkit``) the tests' and benchmarks'."""

from __future__ import annotations

import socket


def free_port(preferred: int | None = None, host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that nothing listens on at the time of asking: ``preferred`` if it is free.

    Otherwise the one the system hands out for port 0. The port is released before it is
    returned, so another process may take it before the caller binds it: ask for it right
    before starting what listens on it.
    """
    for port in (preferred, 0):
        if port is None:
            continue
        with socket.socket() as s:
            try:
                s.bind((host, port))
            except OSError:
                continue
            found: int = s.getsockname()[1]
            return found
    raise OSError(f"no free TCP port on {host}")
