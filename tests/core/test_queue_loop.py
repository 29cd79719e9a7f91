"""The worker loop's command-channel listener against a real Redis."""

from __future__ import annotations

import threading
import uuid
from typing import Any

from redis import Redis
from rq import Queue

from core.queue_loop import LISTENER_WAKE_S, QueueWorker
from testkit.waiting import wait_until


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
    reads = [0]  # the listener's calls of get_message (each waits up to LISTENER_WAKE_S for a message)
    get_message = pubsub.get_message

    def counted_get_message(*args: Any, **kwargs: Any) -> Any:
        reads[0] += 1
        return get_message(*args, **kwargs)

    pubsub.get_message = counted_get_message  # type: ignore[method-assign]  # the real one, counted
    wait_until(lambda: pubsub.subscribed, "the worker never subscribed", timeout_s=10, interval_s=0.01)
    pubsub.unsubscribe()
    wait_until(lambda: not pubsub.subscribed, "the listener did not handle the unsubscribe reply", timeout_s=10,
               interval_s=0.01)
    handled = reads[0]
    wait_until(lambda: reads[0] > handled, "the listener did not wait again after the reply", timeout_s=10,
               interval_s=0.01)  # it is in get_message again, waiting for a subscription that never comes

    stopper = threading.Thread(target=listener.stop, daemon=True)
    stopper.start()
    stopper.join(timeout=10 * LISTENER_WAKE_S)
    assert not stopper.is_alive(), "the listener did not end when stopped"
    assert not listener.is_alive()
    pubsub.close()
