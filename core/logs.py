"""Logs as JSON lines: one object per record on stderr, carrying the ids of the work it is about.

Every process of the system (the API under uvicorn, each worker) logs through the same
formatter, so a log collector can parse each line and follow one search, run, candidate
or job across processes by its ids instead of grepping free text.

- :func:`configure_logging` points the root logger at stderr in this format (a worker
  process calls it once at start).
- :func:`log_context` binds ids for the lines logged inside a block (``contextvars``: per
  thread and per asyncio task); ``extra={"job_id": ...}`` on one call does the same for one line.
- :func:`uvicorn_log_config` is the ``log_config`` of ``uvicorn.run``: uvicorn's own loggers,
  and the app's (root), write the same lines.

A line: ``{"time": "2026-01-01T12:00:00.123Z", "level": "INFO", "logger": "worker.tasks",
"message": "...", "search_id": 3, "job_id": "affnas-cand-7-a0", "exc_info": "Traceback ..."}``.
"""

from __future__ import annotations

import json
import logging
import sys
from collections.abc import Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager
from contextvars import ContextVar
from datetime import UTC, datetime
from types import MappingProxyType
from typing import Any, TextIO

LOG_IDS: tuple[str, ...] = ("search_id", "run_id", "candidate_id", "job_id")
"""The ids a line may carry, from :func:`log_context` or from ``extra=`` (which wins for its one line)."""

_BOUND: ContextVar[Mapping[str, int | str]] = ContextVar("affnas_log_ids", default=MappingProxyType({}))
"""The ids bound by the enclosing :func:`log_context` blocks of this thread or task (never mutated, only replaced)."""


class JsonFormatter(logging.Formatter):
    """A record as one line of JSON: time (ISO 8601, UTC), level, logger, message, bound ids, traceback."""

    def __init__(self, *, use_colors: bool | None = None) -> None:
        # uvicorn sets ``use_colors`` on its formatters' config when run with --use-colors/--no-use-colors;
        # a JSON line has no colours, so the option is accepted and ignored rather than failing the start.
        super().__init__()

    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "time": datetime.fromtimestamp(record.created, tz=UTC).isoformat(timespec="milliseconds")
            .replace("+00:00", "Z"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        bound = _BOUND.get()
        for key in LOG_IDS:
            value = getattr(record, key, None)  # ``extra={...}`` sets attributes on the record
            if value is None:
                value = bound.get(key)
            if value is not None:
                entry[key] = value
        if record.exc_info and not record.exc_text:
            record.exc_text = self.formatException(record.exc_info)
        if record.exc_text:
            entry["exc_info"] = record.exc_text
        if record.stack_info:
            entry["stack_info"] = self.formatStack(record.stack_info)
        # default=str: an id or message argument JSON cannot carry is written as its text, never dropped
        return json.dumps(entry, ensure_ascii=False, default=str)


class JsonLinesHandler(logging.StreamHandler[TextIO]):
    """Writes :class:`JsonFormatter` lines to the *current* ``sys.stderr``.

    Looked up at each record rather than bound once, so a stream replaced after logging was
    configured (a test's capture, a daemon's redirect) still gets the lines. Its class also
    marks the handler :func:`configure_logging` installed, so calling that again replaces it.
    """

    def __init__(self) -> None:
        super().__init__(sys.stderr)
        self.setFormatter(JsonFormatter())

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr  # Handler.handle holds this handler's lock around emit
        super().emit(record)


def configure_logging(level: str = "INFO") -> None:
    """Make the root logger write JSON lines to stderr at ``level`` (a name: ``DEBUG``, ``info``, ...).

    Idempotent: a second call replaces the handler the first installed (one line per record).
    Handlers others added to the root logger stay where they are.
    """
    root = logging.getLogger()
    for handler in [h for h in root.handlers if isinstance(h, JsonLinesHandler)]:
        root.removeHandler(handler)
        handler.close()
    root.addHandler(JsonLinesHandler())
    root.setLevel(level.upper())


def log_context(**ids: int | str | None) -> AbstractContextManager[None]:
    """Bind ``ids`` (any of :data:`LOG_IDS`) to every line logged inside the ``with`` block.

    Blocks nest: an inner block adds its ids to the outer's (or overrides one), and the
    outer's are back on exit. An id given as ``None`` is left out, so a caller may pass an
    id it does not always have. The binding is a ``contextvars`` value: other threads and
    asyncio tasks do not see it (a thread started inside the block does not either; run its
    target in ``contextvars.copy_context()`` to carry the ids over).

    Raises ``TypeError`` naming any key that is not one of :data:`LOG_IDS` (at the call, not at ``with``).
    """
    unknown = sorted(set(ids) - set(LOG_IDS))
    if unknown:
        raise TypeError(f"log_context() got unknown ids: {', '.join(unknown)} (it takes {', '.join(LOG_IDS)})")
    return _bound({key: value for key, value in ids.items() if value is not None})


@contextmanager
def _bound(ids: Mapping[str, int | str]) -> Iterator[None]:
    token = _BOUND.set(MappingProxyType({**_BOUND.get(), **ids}))
    try:
        yield
    finally:
        _BOUND.reset(token)


def uvicorn_log_config() -> dict[str, Any]:
    """``log_config`` for ``uvicorn.run``: uvicorn's loggers and the root logger write JSON lines to stderr.

    The root logger is configured too because uvicorn applies this in every process it
    serves from (``--processes``), where nothing else would configure the app's loggers.
    The layout mirrors uvicorn's default (formatters ``default`` and ``access``, which
    ``--use-colors`` looks up by name); existing loggers stay enabled.
    """
    formatter = {"()": f"{JsonFormatter.__module__}.{JsonFormatter.__qualname__}"}
    handler = f"{JsonLinesHandler.__module__}.{JsonLinesHandler.__qualname__}"
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {"default": dict(formatter), "access": dict(formatter)},
        "handlers": {
            "default": {"class": handler, "formatter": "default"},
            "access": {"class": handler, "formatter": "access"},
        },
        "loggers": {
            "uvicorn": {"handlers": ["default"], "level": "INFO", "propagate": False},
            "uvicorn.error": {"level": "INFO"},
            "uvicorn.access": {"handlers": ["access"], "level": "INFO", "propagate": False},
        },
        "root": {"handlers": ["default"], "level": "INFO"},
    }
