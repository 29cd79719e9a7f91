"""What every benchmark's raw results file records of its run, and how it is written.

A results file (``benchmarks/results/<benchmark>-<UTC time>.json``) starts with its
:func:`provenance`: the benchmark, its command line, when it started, the commit (and whether
the tree had changes) and the machine with its load. :func:`write_results` writes it whole
(a reader never sees half of it), with NaN and infinities as ``null``, since JSON has neither.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def git(*args: str) -> str:
    """``git ARGS`` in the repository: its output, stripped (empty if git fails)."""
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False).stdout.strip()


def machine() -> dict[str, Any]:
    """The platform, CPUs, Python and 1-, 5- and 15-minute load averages now."""
    return {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def provenance(benchmark: str, command: list[str]) -> dict[str, Any]:
    """The benchmark, its command line (``command`` then this process's arguments), start, commit and machine."""
    return {
        "benchmark": benchmark,
        "command": [*command, *sys.argv[1:]],
        "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "commit": git("rev-parse", "HEAD"), "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
        "machine": machine(),
    }


def json_safe(value: Any) -> Any:
    """A copy of ``value`` that JSON can hold: ``nan`` and infinities become ``None``."""
    if isinstance(value, float) and (value != value or value in (float("inf"), float("-inf"))):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def write_results(path: Path, record: dict[str, Any]) -> None:
    """Write ``record`` to ``path`` whole: a temporary file, then a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(json_safe(record), indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)
