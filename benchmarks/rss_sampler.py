"""Run a command as a subprocess and sample its resident memory from ``/proc/<pid>/status`` as it runs.

Every ``interval_s`` the sampler reads ``VmRSS`` (all resident pages), ``RssAnon`` (the process's own
heap and stacks) and ``RssFile`` (resident pages of mapped files: the memory-mapped cache arrays, the
libraries), in KiB, with the time since the start, and ``VmHWM``, the kernel's high-water mark of
``VmRSS`` so far: a peak between two samples counts too (up to the last sample before the exit).
"""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

FIELDS: tuple[str, ...] = ("VmRSS", "RssAnon", "RssFile", "VmHWM")


@dataclass
class Sampled:
    """A finished command: exit status, output, wall time, and its samples ``[t_s, vm_rss, rss_anon, rss_file]``."""

    returncode: int
    stdout: str
    stderr: str
    seconds: float
    started_at: float
    """``time.time()`` when the command started: the samples' zero."""
    samples: list[list[float]] = field(default_factory=list)
    peak_kib: int = 0
    """``VmHWM``: the kernel's high-water mark of ``VmRSS`` (0 when the process ended before it could be read)."""

    def peak_sampled_kib(self) -> int:
        return int(max((s[1] for s in self.samples), default=0))


def read_status(pid: int) -> dict[str, int] | None:
    """``FIELDS`` of ``/proc/<pid>/status`` in KiB, or ``None`` once the process is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text(encoding="ascii")
    except (FileNotFoundError, ProcessLookupError):
        return None
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key in FIELDS:
            out[key] = int(value.split()[0])
    return out if "VmRSS" in out else None  # a zombie has no VmRSS


def run_sampled(command: Sequence[str], *, env: dict[str, str] | None = None, interval_s: float = 0.5,
                cwd: Path | None = None) -> Sampled:
    """Run ``command`` to its end, sampling its memory every ``interval_s``; its output is captured."""
    started_at, start = time.time(), time.perf_counter()
    proc = subprocess.Popen(list(command), env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    out: dict[str, str] = {}
    readers = [threading.Thread(target=lambda name=name, stream=stream: out.__setitem__(name, stream.read()))
               for name, stream in (("stdout", proc.stdout), ("stderr", proc.stderr))]
    for reader in readers:
        reader.start()
    samples: list[list[float]] = []
    peak = 0
    while proc.poll() is None:
        status = read_status(proc.pid)
        if status is not None:
            samples.append([round(time.perf_counter() - start, 3), status["VmRSS"], status.get("RssAnon", 0),
                            status.get("RssFile", 0)])
            peak = max(peak, status.get("VmHWM", 0))
        time.sleep(interval_s)
    for reader in readers:
        reader.join()
    return Sampled(returncode=proc.returncode, stdout=out.get("stdout", ""), stderr=out.get("stderr", ""),
                   seconds=time.perf_counter() - start, started_at=started_at, samples=samples, peak_kib=peak)
