"""What the scale benchmark's measurements share: quantiles, processes' memory, a direct PostgreSQL connection."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import psycopg


def quantile(values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``values``, nearest rank."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def summary_ms(values_s: Sequence[float]) -> dict[str, Any]:
    """Count, median, p95 and max of durations given in seconds, in milliseconds."""
    ms = [v * 1000 for v in values_s]
    return {"n": len(ms), "median_ms": round(statistics.median(ms), 2), "p95_ms": round(quantile(ms, 0.95), 2),
            "max_ms": round(max(ms), 2)}


def memory_kib(pid: int) -> dict[str, int] | None:
    """Resident (RSS) and proportional (PSS: shared pages divided among their sharers) memory of ``pid``, KiB."""
    try:
        text = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except OSError:
        return None
    fields = {line.split(":")[0]: int(line.split()[1]) for line in text.splitlines()[1:] if line.endswith("kB")}
    return {"rss_kib": fields.get("Rss", 0), "pss_kib": fields.get("Pss", 0)}


def connect(database_url: str) -> psycopg.Connection[Any]:
    """A psycopg connection to the SQLAlchemy URL ``database_url`` (``postgresql+psycopg://...``)."""
    return psycopg.connect(database_url.replace("postgresql+psycopg", "postgresql"), autocommit=True)
