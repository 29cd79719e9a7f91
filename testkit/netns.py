"""Network namespaces of a test's own: a process that reaches the host only over a link the test can cut.

:func:`namespaces` makes ``count`` namespaces, each joined to the host by a veth pair with a
/30 of its own in ``10.231.0.0/16`` (the host's end ``.1``, the namespace's ``.2``; only
these two interfaces carry the addresses, so nothing outside the test's namespaces sees
them), and removes them afterwards (removing a namespace removes its pair). The host's
services listen on loopback, which a namespace cannot reach: :meth:`Namespace.relay` puts a
:class:`~testkit.tcpproxy.TcpProxy` on the host's end of the link for each of them.

:meth:`Namespace.argv` runs a command inside the namespace, in a mount namespace of its own
where the directories named ``hidden`` are covered by an empty tmpfs: a worker there cannot
read the API host's data directory even though both live on one machine.
:meth:`Namespace.cut` and :meth:`Namespace.restore` take the host's end of the link down and
up (``ip link set … down``): the namespace's connections stall, as when a cable is pulled.

Needs root (``ip netns``, ``mount``), as CI has on this project's machine; :func:`available`
says why not where it is missing.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shlex
import shutil
import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from testkit.tcpproxy import TcpProxy

SUBNET = "10.231"
"""The /16 the links' /30s are taken from."""
_LOCK = Path("/tmp/affnas-netns.lock")


def available() -> str | None:
    """``None`` when this process can make namespaces; otherwise why not."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns, mount)"
    for tool in ("ip", "unshare", "mount"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed"
    return None


def _ip(*args: str) -> str:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout


@dataclass
class Namespace:
    name: str
    host_interface: str
    host_address: str
    """The host's end of the link: where the namespace reaches the host's services."""
    address: str
    relays: list[TcpProxy] = field(default_factory=list)

    def relay(self, port: int) -> int:
        """Forward ``host_address:port`` to the host's ``127.0.0.1:port``; the port the namespace connects to."""
        proxy = TcpProxy(("127.0.0.1", port), host=self.host_address, port=port)
        self.relays.append(proxy)
        return proxy.port

    def argv(self, command: Sequence[str], hidden: Sequence[Path] = ()) -> list[str]:
        """``command`` run inside the namespace, with each of ``hidden`` covered by an empty tmpfs."""
        mounts = "".join(f"mount -t tmpfs -o size=1m affnas-hidden {shlex.quote(str(path))} && "
                         for path in hidden)
        return ["ip", "netns", "exec", self.name, "unshare", "--mount", "--propagation", "private",
                "sh", "-c", f'{mounts}exec "$@"', "sh", *command]

    def cut(self) -> None:
        """The link goes down: nothing passes between the namespace and the host until :meth:`restore`."""
        _ip("link", "set", self.host_interface, "down")

    def restore(self) -> None:
        _ip("link", "set", self.host_interface, "up")

    def close(self) -> None:
        for proxy in self.relays:
            proxy.close()
        with contextlib.suppress(RuntimeError):
            _ip("netns", "delete", self.name)


def _used_subnets() -> set[str]:
    out = _ip("-o", "-4", "addr", "show")
    return {".".join(word.split("/")[0].split(".")[:3]) for word in out.split() if word.startswith(f"{SUBNET}.")}


def _create(index: int, used: set[str]) -> Namespace:
    third = next(n for n in range(1, 255) if f"{SUBNET}.{n}" not in used)
    used.add(f"{SUBNET}.{third}")
    tag = f"{os.getpid() % 100000}x{index}"
    ns = Namespace(f"affnas-{tag}", f"afn{tag}h", f"{SUBNET}.{third}.1", f"{SUBNET}.{third}.2")
    inner = f"afn{tag}n"
    _ip("netns", "add", ns.name)
    try:
        _ip("link", "add", ns.host_interface, "type", "veth", "peer", "name", inner)
        _ip("link", "set", inner, "netns", ns.name)
        _ip("addr", "add", f"{ns.host_address}/30", "dev", ns.host_interface)
        _ip("link", "set", ns.host_interface, "up")
        for args in (("addr", "add", f"{ns.address}/30", "dev", inner), ("link", "set", inner, "up"),
                     ("link", "set", "lo", "up")):
            _ip("netns", "exec", ns.name, "ip", *args)
    except Exception:
        ns.close()
        raise
    return ns


@contextmanager
def namespaces(count: int) -> Iterator[list[Namespace]]:
    """``count`` namespaces, each linked to the host; removed, with their links and relays, on exit."""
    made: list[Namespace] = []
    try:
        with open(_LOCK, "a") as lock:  # two test processes never take the same /30
            fcntl.flock(lock, fcntl.LOCK_EX)
            used = _used_subnets()
            for index in range(count):
                made.append(_create(index, used))
        yield made
    finally:
        for ns in made:
            ns.close()
