"""A predictor search through the real queue: jobs taken from Redis, run by the worker's job function.

The training step is :class:`LearnableTrainer` (no torch: :func:`tests.support.predicting.learnable_accuracy`
of the task's genome); one child's worker is taken for dead mid-training and its job requeued.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from sqlalchemy import select

from core.db.models import Candidate, FinalModel, Generation, Run, Search
from core.jobs import Job, JobKind, StaleJob
from core.orchestrator import Orchestrator
from core.predictor import MODEL, clear_cache
from core.queueing import JobQueue, get_queue
from core.results import EvaluationResult
from core.settings import Settings
from core.states import FINISHED, SearchStatus
from server.store import Store
from tests.support.doubles import StubTrainer
from tests.support.planning import drive
from tests.support.predicting import learnable_accuracy, learnable_result, new_team, team_search
from worker import tasks
from worker.context import WorkerContext

CHILDREN = 4
DEADLINE_S = 120.0


@dataclass
class LearnableTrainer(StubTrainer):
    """:class:`StubTrainer` whose child reaches :func:`learnable_accuracy` of its genome."""

    def train_child(self, task, on_epoch, should_stop, should_prune=None) -> EvaluationResult:  # type: ignore[no-untyped-def]
        self._epochs(task, on_epoch, should_stop)
        acc = learnable_accuracy(task.genome)
        return EvaluationResult(val_accuracy={"background": acc, "grasp": acc, "dont_grasp": acc, "mean": acc},
                                val_miou=acc, val_loss=1 - acc, penalty=1 - acc, epochs_run=self.epochs,
                                train_seconds=0.1)


@pytest.fixture(autouse=True)
def fresh_fits() -> Iterator[None]:
    clear_cache()
    yield
    clear_cache()


@pytest.fixture
def orchestrator_real(store: Store, settings: Settings) -> Orchestrator:
    return Orchestrator(store.session_factory, JobQueue(get_queue(settings.model_copy(update={"heartbeat_s": 0.05}))))


def job_of(store: Store, job_id: str) -> Job | None:
    """The child's or final training's job under ``job_id`` (``None``: no row holds it any more)."""
    with store.session_factory() as s:
        child = s.scalars(select(Candidate).where(Candidate.job_id == job_id)).first()
        if child is not None:
            return Job(JobKind.TRAIN, child.id, job_id)
        final = s.scalars(select(FinalModel).where(FinalModel.job_id == job_id)).first()
        return Job(JobKind.FINAL, final.id, job_id) if final is not None else None


def test_a_predictor_search_runs_from_the_queue_and_survives_a_requeued_child(store, settings, orchestrator_real):
    team = new_team(store)
    drive(store.session_factory, team_search(store, team, strategy="random", flops_multipliers=[1.0, 2.0],
                                             generations=2, children=5), learnable_result)  # the team's history
    sid = team_search(store, team, predictor=True, strategy="random", flops_multipliers=[1.0], generations=2,
                      children=CHILDREN, seed=9)  # not the history's samples: every child trains
    trainer = LearnableTrainer(epochs=2)
    ctx = WorkerContext(settings=settings.model_copy(update={"heartbeat_s": 0.05}), orchestrator=orchestrator_real,
                        worker_name="predictor-worker", threads=1, trainer=trainer)

    def dies_once(epoch: int) -> None:  # the first child of generation 2 to train: its worker is taken for dead
        job = trainer.calls[-1].job
        if died or epoch != 1 or job.kind is not JobKind.TRAIN:
            return
        with store.session_factory() as s:
            if s.get_one(Candidate, job.target_id).generation != 2:
                return
        died.append(job)
        orchestrator_real.retry_stale(StaleJob(job, attempts=0, worker="predictor-worker", search_id=sid))

    died: list[Job] = []
    trainer.during_epoch = dies_once
    orchestrator_real.start_search(sid)
    done: set[str] = set()
    deadline = time.monotonic() + DEADLINE_S
    while True:
        with store.session_factory() as s:
            status = s.get_one(Search, sid).status
        if status in FINISHED or time.monotonic() > deadline:
            break
        waiting = [j for j in orchestrator_real.queue.queue.get_job_ids() if j not in done]
        assert waiting, f"search {sid} is {status} with nothing on the queue"
        for job_id in waiting:
            done.add(job_id)
            job = job_of(store, job_id)
            if job is not None:
                tasks.run_job(ctx, job)
    assert status == SearchStatus.SUCCEEDED
    with store.session_factory() as s:
        run = s.scalars(select(Run).where(Run.search_id == sid)).one()
        records = [g.predictor for g in s.scalars(select(Generation).where(Generation.run_id == run.id)
                                                  .order_by(Generation.index))]
        children = s.scalars(select(Candidate).where(Candidate.run_id == run.id, Candidate.slot.is_not(None))).all()
    assert len(died) == 1 and next(c for c in children if c.id == died[0].target_id).attempts == 1
    assert [(r["model"], r["proposed"], r["trained"], r["explored"]) for r in records] == [(MODEL, 16, 4, 1)] * 2
    assert len(children) == 2 * CHILDREN and all(c.predicted_accuracy is not None for c in children)
