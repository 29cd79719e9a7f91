"""Redis memory per queued job: K training jobs enqueued as the planner's jobs are (``JobQueue.enqueue``)."""

from __future__ import annotations

from typing import Any

from redis import Redis
from rq import Queue

from core.jobs import Job, JobKind, job_id_for
from core.queueing import JobQueue
from testkit import services


def redis_memory(jobs: int) -> dict[str, Any]:
    """Enqueue ``jobs`` jobs on an empty Redis database of its own; ``used_memory`` before and after (INFO memory).

    ``used_memory`` is the whole server's, so other clients' keys on the shared server move it too: the
    figure is the difference over this process's burst of enqueues, read back to back.
    """
    with services.claimed_redis_db() as db:
        connection = Redis.from_url(services.redis_url(db))
        queue = JobQueue(Queue("affnas-scale", connection=connection))
        before = int(connection.info("memory")["used_memory"])
        for target in range(1, jobs + 1):
            queue.enqueue(Job(JobKind.TRAIN, target, job_id_for(JobKind.TRAIN, target, 1)))
        after = int(connection.info("memory")["used_memory"])
        keys = int(connection.dbsize())
        sample = connection.memory_usage(f"rq:job:{job_id_for(JobKind.TRAIN, 1, 1)}") or 0
        connection.close()
    return {"jobs": jobs, "used_memory_before_bytes": before, "used_memory_after_bytes": after,
            "bytes_per_job": (after - before) / jobs, "keys_in_db": keys, "job_hash_bytes": int(sample)}
