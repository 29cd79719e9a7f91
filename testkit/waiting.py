"""Waiting on an observed condition, with a deadline and a message, instead of sleeping a guessed time."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


class WaitTimeout(AssertionError):
    """The condition did not hold by the deadline (an assertion: the test states what it waited for)."""


def wait_until(
    condition: Callable[[], T | None],
    message: str | Callable[[], str],
    timeout_s: float = 20.0,
    interval_s: float = 0.05,
    retry_on: tuple[type[BaseException], ...] = (),
) -> T:
    """Calls ``condition`` until it returns a truthy value, and returns that value.

    At the deadline raises :class:`WaitTimeout` with ``message`` (a callable is called then, so
    it can say what was last seen) and the last exception in ``retry_on`` that ``condition``
    raised, if any; other exceptions propagate at once. It is checked once more after the
    deadline, so a slow host that is late by one poll still sees the condition.
    """
    deadline = time.monotonic() + timeout_s
    last: BaseException | None = None
    while True:
        late = time.monotonic() >= deadline
        try:
            value = condition()
        except retry_on as exc:
            last = exc
        else:
            if value:
                return value
        if late:
            text = message() if callable(message) else message
            raise WaitTimeout(f"after {timeout_s:g} s: {text}" + (f" (last error: {last!r})" if last else ""))
        time.sleep(interval_s)


def process_ended(pid: int) -> bool:
    """Whether process ``pid`` is gone or a zombie (ended, not yet reaped by its parent); Linux's ``/proc``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return stat.rpartition(")")[2].split()[0] in ("Z", "X")
