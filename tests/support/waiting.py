"""Waiting on an observed condition (a row, a key, a process) instead of sleeping for a guessed time."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def wait_until(condition: Callable[[], T], *, timeout_s: float, what: str, interval_s: float = 0.02) -> T:
    """Call ``condition`` until it returns something truthy, and return that.

    Fails with ``AssertionError`` saying ``what`` was awaited when ``timeout_s`` seconds pass
    first; the condition is asked once more at the deadline, so a slow host fails only when
    the thing really did not happen.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            value = condition()
            if value:
                return value
            raise AssertionError(f"waited {timeout_s:g} s for {what}, in vain")
        time.sleep(interval_s)


def process_ended(pid: int) -> bool:
    """Whether process ``pid`` is gone or a zombie (ended, not yet reaped by its parent); Linux's ``/proc``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return stat.rpartition(")")[2].split()[0] in ("Z", "X")
