"""A reconciler pass and the planner's transaction for a finished child, with many active searches.

The searches are recorded and started through the planner (``Orchestrator.start_search``: generation 1
spawned, its children ``queued`` and enqueued on Redis), spread over ``teams`` teams; a share of the
queued children is then claimed as workers claim them (``running``, with a fresh heartbeat). Nothing
trains. Then:

- *reconciler pass*: :meth:`core.reconciler.Reconciler.run_once`, as ``affnas serve``'s reconciler
  thread calls it, repeated; every queued row is older than the enqueue grace, so each pass reads all
  of them and asks Redis which jobs it holds. ``stale_after_s`` is an hour, so no running row is
  stale and the passes change nothing (each pass's report is checked to be empty);
- *planner transaction*: ``planner.finish`` of a claimed child with a simulated result, in its own
  transaction (``core.orchestrator.in_transaction``), for children drawn at random across searches.
"""

from __future__ import annotations

import random
import time
from functools import partial
from typing import Any

from redis import Redis
from rq import Queue

from benchmarks.scale_common import connect, summary_ms
from core import planner
from core.datasets.catalog import BUILTIN
from core.db.migrate import upgrade
from core.db.session import dispose_engines, normalize_url, sessionmaker_for
from core.jobs import Job, JobKind
from core.orchestrator import Orchestrator, create_search, in_transaction
from core.queueing import JobQueue
from core.reconciler import ENQUEUE_GRACE_S, Reconciler
from core.results import EpochRecord, EvaluationResult, ValAccuracy
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from testkit import services

STALE_AFTER_S = 3600.0
MULTIPLIERS = [0.5, 1.0]
CHILDREN = 8


def simulated_result(rng: random.Random) -> EvaluationResult:
    """A child's result as the simulated trainer reports one (marked simulated)."""
    acc = rng.uniform(0.4, 0.8)
    return EvaluationResult(val_accuracy=ValAccuracy(background=acc, grasp=acc, dont_grasp=acc, mean=acc),
                            val_miou=acc, val_loss=1 - acc, penalty=1 - acc, epochs_run=2, train_seconds=1.0,
                            history=[EpochRecord(epoch=e, train_loss=1.0, val_loss=1 - acc, val_accuracy_mean=acc)
                                     for e in (1, 2)], simulated=True)


def _start_searches(orchestrator: Orchestrator, store: Store, searches: int, teams: int) -> list[int]:
    team_ids = [store.create_team(f"scale-{i}")[0].id for i in range(teams)]
    ids = []
    for i in range(searches):
        request = SearchRequest(dataset="synthetic", flops_multipliers=MULTIPLIERS, generations=10,
                                children=CHILDREN, epochs=2, seed=i)
        search_id = create_search(orchestrator.session_factory, new_search(
            team_ids[i % teams], request, BUILTIN["synthetic"], STM32F746G_DISCO, request.resolved_space()))
        orchestrator.start_search(search_id)
        ids.append(search_id)
    return ids


def _claim_share(orchestrator: Orchestrator, database_url: str, running_share: float, rng: random.Random) -> list[Job]:
    """Claim ``running_share`` of the queued children as workers would (RQ's copy leaves the queue too)."""
    with connect(database_url) as conn:
        queued = conn.execute("SELECT id, job_id FROM candidates WHERE status = 'queued' ORDER BY id").fetchall()
    picked = rng.sample(queued, round(running_share * len(queued)))
    jobs = []
    for k, (target, job_id) in enumerate(picked):
        job = Job(JobKind.TRAIN, target, job_id)
        if orchestrator.claim(job, f"scale-worker-{k % 64}") is not None:
            orchestrator.queue.queue.remove(job_id)
            jobs.append(job)
    return jobs


def reconciler_and_planner(searches: int, teams: int, passes: int, finishes: int,
                           running_share: float = 0.25, seed: int = 0) -> dict[str, Any]:
    """Set up ``searches`` active searches and time reconciler passes and planner transactions (see the module)."""
    rng = random.Random(seed)
    name, url = services.create_database("scale")
    try:
        with services.claimed_redis_db() as db:
            url = normalize_url(url)
            upgrade(url)
            factory = sessionmaker_for(url)
            queue = JobQueue(Queue("affnas-scale", connection=Redis.from_url(services.redis_url(db))))
            orchestrator = Orchestrator(factory, queue)
            started = time.perf_counter()
            _start_searches(orchestrator, Store(factory), searches, teams)
            setup_s = time.perf_counter() - started
            running = _claim_share(orchestrator, url, running_share, rng)
            claim_s = time.perf_counter() - started - setup_s
            with connect(url) as conn:
                conn.execute("ANALYZE")
                counts = dict(conn.execute("SELECT status, count(*) FROM candidates GROUP BY status").fetchall())
            time.sleep(max(0.0, ENQUEUE_GRACE_S + 0.5 - claim_s))  # the last claims' searches' rows past the grace
            reconciler = Reconciler(orchestrator, STALE_AFTER_S)
            pass_s, changed = [], 0
            for _ in range(passes):
                t = time.perf_counter()
                report = reconciler.run_once()
                pass_s.append(time.perf_counter() - t)
                changed += bool(report)
            finish_s, spawned = [], 0
            for job in rng.sample(running, min(finishes, len(running))):
                result = simulated_result(rng)
                t = time.perf_counter()
                jobs = in_transaction(factory, partial(planner.finish, job=job, outcome=result))
                finish_s.append(time.perf_counter() - t)
                spawned += bool(jobs)
            redis_jobs = queue.queue.count
    finally:
        dispose_engines()
        services.drop_database(name)
    return {"searches": searches, "teams": teams, "candidates_by_status": counts, "redis_queued_jobs": redis_jobs,
            "setup_s": round(setup_s, 2), "claim_s": round(claim_s, 2), "stale_after_s": STALE_AFTER_S,
            "reconciler_pass": {**summary_ms(pass_s), "passes_that_changed_something": changed},
            "planner_finish": {**summary_ms(finish_s), "that_closed_a_generation": spawned}}
