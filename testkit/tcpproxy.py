"""A TCP proxy that a test can cut: every connection through it dies, and new ones are refused.

Used to make PostgreSQL unreachable for a while without touching the server the other
tests share (the stack under test connects to the proxy, the proxy to the real server), and
to let processes in a network namespace of a test's own reach the host's loopback services
(:mod:`testkit.netns`: the proxy listens on the host's end of the namespace's link).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager


class TcpProxy:
    """Forwards ``<host>:<port>`` to ``target``; :meth:`cut` drops and refuses connections for a while.

    ``host``: the address it listens on (loopback by default); ``port``: 0 for a free one."""

    def __init__(self, target: tuple[str, int], host: str = "127.0.0.1", port: int = 0) -> None:
        self.target = target
        self.host = host
        self._listener = socket.create_server((host, port))
        self.port: int = self._listener.getsockname()[1]
        self._lock = threading.Lock()
        self._open: set[socket.socket] = set()
        self._cut_until = 0.0
        self._closed = False
        self.refused = 0
        """Connections refused while the proxy was cut."""
        threading.Thread(target=self._accept, name="tcpproxy-accept", daemon=True).start()

    def cut(self, seconds: float) -> None:
        """From now on for ``seconds``: every open connection is closed and every new one refused."""
        with self._lock:
            self._cut_until = time.monotonic() + seconds
            doomed, self._open = self._open, set()
        for sock in doomed:
            _close(sock)

    def is_cut(self) -> bool:
        return time.monotonic() < self._cut_until

    def close(self) -> None:
        self._closed = True
        _close(self._listener)
        self.cut(0)

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            if self.is_cut():
                self.refused += 1
                _close(client)
                continue
            try:
                upstream = socket.create_connection(self.target, timeout=5)
            except OSError:
                _close(client)
                continue
            upstream.settimeout(None)
            with self._lock:
                self._open |= {client, upstream}
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    def _pipe(self, source: socket.socket, sink: socket.socket) -> None:
        try:
            while data := source.recv(65536):
                sink.sendall(data)
        except OSError:
            pass
        finally:
            with self._lock:
                self._open -= {source, sink}
            _close(source)
            _close(sink)


def _close(sock: socket.socket) -> None:
    with contextlib.suppress(OSError):
        sock.shutdown(socket.SHUT_RDWR)
    with contextlib.suppress(OSError):
        sock.close()


@contextmanager
def tcp_proxy(target: tuple[str, int], host: str = "127.0.0.1", port: int = 0) -> Iterator[TcpProxy]:
    proxy = TcpProxy(target, host, port)
    try:
        yield proxy
    finally:
        proxy.close()
