"""The worker loop's command-channel listener against a real Redis."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable

from redis import Redis
from rq import Queue

from core.queue_loop import LISTENER_WAKE_S, QueueWorker


def _until(condition: Callable[[], bool], timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_a_listener_that_has_read_the_unsubscribe_reply_still_ends_when_stopped(redis_url: str) -> None:
    # the order RQ stops in: unsubscribe, then stop and join the listener. Here the listener
    # reads the unsubscribe reply and goes back to waiting before the stop comes, the case
    # in which RQ's own listener (60 s waits) kept an idle worker from stopping for a minute.
    connection = Redis.from_url(redis_url)
    worker = QueueWorker([Queue("affnas-test", connection=connection)], connection=connection,
                         name=f"listener-{uuid.uuid4().hex[:8]}", stopping=threading.Event())
    worker.subscribe()
    assert worker.pubsub is not None and worker.pubsub_thread is not None
    pubsub, listener = worker.pubsub, worker.pubsub_thread
    _until(lambda: pubsub.subscribed)
    pubsub.unsubscribe()
    _until(lambda: not pubsub.subscribed)  # the listener has handled the reply
    time.sleep(0.2)  # and is waiting again

    stopper = threading.Thread(target=listener.stop, daemon=True)
    stopper.start()
    stopper.join(timeout=10 * LISTENER_WAKE_S)
    assert not stopper.is_alive(), "the listener did not end when stopped"
    assert not listener.is_alive()
    pubsub.close()
