"""`affnas worker`: one RQ worker process on the training queue (the loop is :mod:`core.queue_loop`).

Torch, the worker modules and the memory-mapped dataset caches are loaded once and reused
by every job, which matters when a child trains for seconds. Scale by starting more
processes, one per core.
"""

from __future__ import annotations

import os

from core.logs import configure_logging
from core.queue_loop import serve_queue
from core.queueing import get_queue, get_redis
from core.settings import SIMULATED, get_settings


def work(*, threads: int, name: str | None, burst: bool) -> int:
    """Take jobs from the queue until stopped (or, with ``burst``, until it is empty); the exit status.

    A worker with the simulated trainer (``AFFNAS_TRAINER=simulated``, which the caller has let through) loads
    neither torch nor the allocator's settings: it trains nothing.
    """
    from worker import allocator, context

    settings = get_settings()
    real = settings.trainer != SIMULATED
    if settings.worker_nice:
        os.nice(settings.worker_nice)  # a worker trains in the background of the API it shares a machine with
    if real:
        import torch

        torch.set_num_threads(threads)
    context.configure(name=name, threads=threads)
    ctx = context.get_context()
    configure_logging()  # JSON lines; RQ finds the root handler and adds none of its own
    if real:
        allocator.configure(settings.worker_keep_freed_memory)
    connection = get_redis(settings)
    return serve_queue(get_queue(settings, connection), connection, name=ctx.worker_name, burst=burst)
