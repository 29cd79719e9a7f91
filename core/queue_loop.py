"""One RQ worker loop that outlives Redis going away: `affnas worker` and `affnas board-agent` both run it.

Jobs run in-process (``SimpleWorker``): whatever the job functions load (torch, the
dataset caches, a board's toolchain) is loaded once and reused by every job.

RQ's loop ends when Redis goes away under it (restarted, unreachable). The process does
not: it starts the loop again, waiting longer each time Redis is still not there, until
it is asked to stop (SIGTERM or SIGINT) or, with ``burst``, the queue is empty.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from redis import Redis
from redis.exceptions import RedisError
from rq import Queue, SimpleWorker

log = logging.getLogger(__name__)

RESTART_BACKOFF_S = (1.0, 2.0, 5.0, 10.0, 30.0)
"""Waits before starting RQ's loop again after it ended without being asked to (the last one repeats)."""
HEALTHY_LOOP_S = 60.0
"""A loop that ran this long before it ended starts the waits over."""
LISTENER_WAKE_S = 0.5
"""How often the command-channel listener looks whether it is asked to end (a stop waits at most this)."""


class QueueWorker(SimpleWorker):
    """RQ's in-process worker that tells a requested stop (a signal) from a loop that broke."""

    def __init__(self, *args: Any, stopping: threading.Event, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.stopping = stopping

    def request_stop(self, signum: Any, frame: Any) -> None:
        self.stopping.set()
        super().request_stop(signum, frame)

    def subscribe(self) -> None:
        """RQ's subscription to the worker's command channel, with a listener that wakes every :data:`LISTENER_WAKE_S`.

        RQ's listener waits up to 60 s at a time. On stopping, RQ unsubscribes and then joins
        the listener, and redis-py 8 waits for it to end; a listener that has read the
        unsubscribe reply first waits out those 60 s for a subscription that never comes, so an
        idle worker sometimes took a minute to stop on SIGTERM.
        """
        self.log.info("Worker %s: subscribing to channel %s", self.name, self.pubsub_channel_name)
        self.pubsub = self.connection.pubsub()
        self.pubsub.subscribe(**{self.pubsub_channel_name: self.handle_payload})
        self.pubsub_thread = self.pubsub.run_in_thread(  # type: ignore[assignment]  # RQ declares it as None
            sleep_time=LISTENER_WAKE_S, daemon=True, exception_handler=self._pubsub_exception_handler)


def serve_queue(queue: Queue, connection: Redis, *, name: str, burst: bool) -> int:
    """Take jobs from ``queue`` until stopped (or, with ``burst``, until it is empty); the exit status.

    RQ worker names must be unique among live workers; ``name`` (host:pid by default) already
    is. A loop started again takes a new one, in case Redis still holds the registration of
    the loop that broke.
    """
    base_name = name.replace(" ", "_")
    stopping = threading.Event()
    incarnation = failures = 0
    while True:
        rq_name = base_name if incarnation == 0 else f"{base_name}~{incarnation}"
        worker = QueueWorker([queue], connection=connection, name=rq_name, stopping=stopping)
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
