"""`affnas worker`: one RQ worker process on the search queue.

It runs jobs in-process (``SimpleWorker``): torch, the worker modules and the
memory-mapped dataset caches are loaded once and reused by every job, which matters
when a child trains for seconds. Scale by starting more processes, one per core.
"""

from __future__ import annotations

import logging

from rq import SimpleWorker

from core.queueing import get_queue, get_redis
from core.settings import get_settings


def work(*, threads: int, name: str | None, burst: bool) -> int:
    """Take jobs from the queue until stopped (or, with ``burst``, until it is empty); the exit status."""
    import torch

    from worker import context

    settings = get_settings()
    torch.set_num_threads(threads)
    context.configure(name=name, threads=threads)
    ctx = context.get_context()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    connection = get_redis(settings)
    # RQ worker names must be unique among live workers; the host:pid default already is.
    worker = SimpleWorker([get_queue(settings, connection)], connection=connection,
                          name=ctx.worker_name.replace(" ", "_"))
    worker.work(burst=burst, logging_level="INFO")
    return 0
