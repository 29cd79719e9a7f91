"""`affnas worker`: one RQ worker process on the search queue.

It runs jobs in-process (``SimpleWorker``): torch, the worker modules and the
memory-mapped dataset caches are loaded once and reused by every job, which matters
when a child trains for seconds. Scale by starting more processes, one per core.
"""

from __future__ import annotations

import argparse
import logging

from rq import SimpleWorker

from core.queueing import get_queue, get_redis
from core.settings import get_settings


def run_worker(args: argparse.Namespace) -> int:
    import torch

    from worker import context

    settings = get_settings()
    threads = int(args.threads or settings.torch_threads)
    torch.set_num_threads(threads)
    context.configure(name=getattr(args, "name", None), threads=threads)
    ctx = context.get_context()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    connection = get_redis(settings)
    worker = SimpleWorker([get_queue(settings, connection)], connection=connection, name=_rq_name(ctx.worker_name))
    worker.work(burst=bool(args.burst), logging_level="INFO")
    return 0


def _rq_name(name: str) -> str:
    # RQ worker names must be unique among live workers; the host:pid default already is.
    return name.replace(" ", "_")
