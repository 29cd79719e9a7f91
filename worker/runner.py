"""`affnas worker`: one RQ worker process on the search queue.

It runs jobs in-process (``SimpleWorker``): torch, the worker modules and the
memory-mapped dataset caches are loaded once and reused by every job, which matters
when a child trains for seconds. Scale by starting more processes, one per core.

RQ's loop ends when Redis goes away under it (restarted, unreachable). The process does
not: it starts the loop again, waiting longer each time Redis is still not there, until
it is asked to stop (SIGTERM or SIGINT) or, with ``--burst``, the queue is empty.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from typing import Any

from redis.exceptions import RedisError
from rq import SimpleWorker

from core.logs import configure_logging
from core.queueing import get_queue, get_redis
from core.settings import get_settings

log = logging.getLogger(__name__)

RESTART_BACKOFF_S = (1.0, 2.0, 5.0, 10.0, 30.0)
"""Waits before starting RQ's loop again after it ended without being asked to (the last one repeats)."""
HEALTHY_LOOP_S = 60.0
"""A loop that ran this long before it ended starts the waits over."""


class QueueWorker(SimpleWorker):
    """RQ's in-process worker that tells a requested stop (a signal) from a loop that broke."""

    def __init__(self, *args: Any, stopping: threading.Event, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.stopping = stopping

    def request_stop(self, signum: Any, frame: Any) -> None:
        self.stopping.set()
        super().request_stop(signum, frame)


def work(*, threads: int, name: str | None, burst: bool) -> int:
    """Take jobs from the queue until stopped (or, with ``burst``, until it is empty); the exit status."""
    import torch

    from worker import context

    settings = get_settings()
    if settings.worker_nice:
        os.nice(settings.worker_nice)  # a worker trains in the background of the API it shares a machine with
    torch.set_num_threads(threads)
    context.configure(name=name, threads=threads)
    ctx = context.get_context()
    configure_logging()  # JSON lines; RQ finds the root handler and adds none of its own
    connection = get_redis(settings)
    stopping = threading.Event()
    # RQ worker names must be unique among live workers; the host:pid default already is. A loop started
    # again takes a new one, in case Redis still holds the registration of the loop that broke.
    base_name = ctx.worker_name.replace(" ", "_")
    incarnation = failures = 0
    while True:
        rq_name = base_name if incarnation == 0 else f"{base_name}~{incarnation}"
        worker = QueueWorker([get_queue(settings, connection)], connection=connection, name=rq_name,
                             stopping=stopping)
        started = time.monotonic()
        try:
            worker.work(burst=burst, logging_level="INFO")
            if burst or stopping.is_set():
                return 0
            problem = "RQ's loop ended"
        except RedisError as exc:
            problem = f"Redis is unreachable ({exc})"
        incarnation += 1
        failures = 0 if time.monotonic() - started > HEALTHY_LOOP_S else failures + 1
        wait = RESTART_BACKOFF_S[min(failures, len(RESTART_BACKOFF_S) - 1)]
        log.warning("worker %s: %s; starting the loop again in %.0f s", base_name, problem, wait)
        if stopping.wait(wait):
            return 0
