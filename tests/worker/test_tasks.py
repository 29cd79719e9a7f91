"""The worker's job functions on PostgreSQL and SQLite, with the training step replaced by :class:`StubTrainer`.

These run :func:`worker.tasks.run_job` in-process against the real store and a real Redis
queue: claim, heartbeat and progress, a claim lost to the reconciler, a cancel seen
mid-training, a result written once. The end-to-end tests (tests/e2e) run the same
functions in real worker processes with real training.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import select

from core import job_runner
from core.db.models import Candidate, FinalArtifact, FinalModel, Search
from core.jobs import Job, JobKind, StaleJob
from core.orchestrator import Orchestrator
from core.queueing import JobQueue, get_queue
from core.settings import Settings
from server.store import Store
from testkit.waiting import wait_until
from tests.support.doubles import StubTrainer
from tests.support.planning import make_search, stand_in_final
from worker import tasks
from worker.context import WorkerContext

HEARTBEAT_S = 0.05


@pytest.fixture
def fast_settings(settings: Settings) -> Settings:
    return settings.model_copy(update={"heartbeat_s": HEARTBEAT_S})


@pytest.fixture
def orchestrator_real(store: Store, fast_settings: Settings) -> Orchestrator:
    return Orchestrator(store.session_factory, JobQueue(get_queue(fast_settings)))


@pytest.fixture
def stub() -> StubTrainer:
    return StubTrainer()


@pytest.fixture
def ctx(fast_settings: Settings, orchestrator_real: Orchestrator, stub: StubTrainer) -> WorkerContext:
    return WorkerContext(settings=fast_settings, orchestrator=orchestrator_real, worker_name="stub-worker",
                         threads=1, trainer=stub)


@pytest.fixture
def search_id(store: Store, orchestrator_real: Orchestrator) -> Iterator[int]:
    sid = make_search(store, flops_multipliers=[1.0], generations=2, children=3)
    orchestrator_real.start_search(sid)
    yield sid


def queued_jobs(store: Store, search_id: int) -> list[Job]:
    with store.session_factory() as s:
        rows = s.scalars(select(Candidate).where(Candidate.search_id == search_id, Candidate.status == "queued")
                         .order_by(Candidate.id)).all()
        return [Job(JobKind.TRAIN, c.id, c.job_id) for c in rows if c.job_id]


def row(store: Store, candidate_id: int) -> Candidate:
    with store.session_factory() as s:
        return s.get_one(Candidate, candidate_id)


def test_a_job_claims_trains_and_writes_its_result_once(ctx, store, search_id, stub):
    job = queued_jobs(store, search_id)[0]
    assert tasks.run_job(ctx, job) == tasks.RECORDED_RESULT
    done = row(store, job.target_id)
    assert (done.status, done.worker, done.penalty, done.val_acc_mean) == ("succeeded", "stub-worker", 0.25, 0.75)
    assert done.progress_epoch == stub.epochs and done.heartbeat_at is None and done.error is None
    assert [t.job for t in stub.calls] == [job]
    assert stub.calls[0].genome.canonical() == done.canonical and stub.calls[0].recipe.epochs == 1
    assert tasks.run_job(ctx, job) == job_runner.NOT_CLAIMED  # the job ran twice: nothing changes
    assert row(store, job.target_id).finished_at == done.finished_at and len(stub.calls) == 1
    with store.session_factory() as s:
        assert s.get_one(Search, search_id).status == "running"


def test_the_last_child_of_a_generation_enqueues_the_next(ctx, store, search_id, orchestrator_real):
    first = queued_jobs(store, search_id)
    for job in first:
        assert tasks.run_job(ctx, job) == tasks.RECORDED_RESULT
    second = queued_jobs(store, search_id)
    assert len(second) == 3 and not {j.target_id for j in second} & {j.target_id for j in first}
    assert set(orchestrator_real.queue.queue.get_job_ids()) >= {j.job_id for j in second}


def test_heartbeats_refresh_the_row_while_it_trains_and_record_progress(ctx, store, search_id, stub):
    job = queued_jobs(store, search_id)[0]
    seen: list[tuple[str, int | None, float, float]] = []

    def heartbeat_at() -> float:
        at = row(store, job.target_id).heartbeat_at
        assert at is not None
        return at.timestamp()

    def look(epoch: int) -> None:  # mid-epoch: only the heartbeat thread writes the row now
        before = heartbeat_at()
        wait_until(lambda: heartbeat_at() > before, timeout_s=30,
                   message=f"the heartbeat thread to refresh the row during epoch {epoch}")
        current = row(store, job.target_id)
        seen.append((current.status, current.progress_epoch, before, heartbeat_at()))

    stub.during_epoch = look
    stub.epochs = 3
    assert tasks.run_job(ctx, job) == tasks.RECORDED_RESULT
    assert [(status, epoch) for status, epoch, _, _ in seen] == [("running", 1), ("running", 2), ("running", 3)]
    assert all(after > before for _, _, before, after in seen), seen


def test_a_claim_lost_to_the_reconciler_stops_training_and_writes_nothing(ctx, store, search_id, stub,
                                                                          orchestrator_real):
    job = queued_jobs(store, search_id)[0]

    def requeued_meanwhile(epoch: int) -> None:
        if epoch == 1:  # as if the reconciler thought this worker dead
            orchestrator_real.retry_stale(StaleJob(job, attempts=0, worker="stub-worker", search_id=search_id))

    stub.during_epoch = requeued_meanwhile
    stub.epochs = 5
    assert tasks.run_job(ctx, job) == job_runner.LOST
    lost = row(store, job.target_id)
    assert (lost.status, lost.attempts, lost.job_id) == ("queued", 1, f"affnas-cand-{job.target_id}-a1")
    assert lost.penalty is None and "stopped sending heartbeats" in (lost.error or "")
    assert tasks.run_job(ctx, Job(JobKind.TRAIN, job.target_id, lost.job_id)) == tasks.RECORDED_RESULT


def test_a_cancel_seen_mid_training_is_recorded_and_nothing_follows(ctx, store, search_id, stub,
                                                                    orchestrator_real):
    jobs = queued_jobs(store, search_id)

    def cancelled_meanwhile(epoch: int) -> None:
        if epoch == 1:
            orchestrator_real.cancel_search(search_id)

    stub.during_epoch = cancelled_meanwhile
    stub.epochs = 5
    assert tasks.run_job(ctx, jobs[0]) == tasks.RECORDED_CANCEL
    assert len(stub.calls) == 1
    with store.session_factory() as s:
        rows = {c.id: c for c in s.scalars(select(Candidate).where(Candidate.search_id == search_id))}
        assert s.get_one(Search, search_id).status == "cancelled"
    running = rows[jobs[0].target_id]
    assert (running.status, running.error) == ("failed", "cancelled during training")
    assert {rows[j.target_id].error for j in jobs[1:]} == {"cancelled before training"}
    assert tasks.run_job(ctx, jobs[1]) == job_runner.NOT_CLAIMED
    # the queued children's jobs are withdrawn; the one this test ran by hand was never taken off the queue
    assert orchestrator_real.queue.queue.get_job_ids() == [jobs[0].job_id]


def test_a_training_that_raises_is_recorded_failed_with_its_error(ctx, store, search_id, stub):
    stub.fail_with = RuntimeError("injected failure")
    job = queued_jobs(store, search_id)[0]
    assert tasks.run_job(ctx, job) == tasks.RECORDED_ERROR
    failed = row(store, job.target_id)
    assert (failed.status, failed.error) == ("failed", "RuntimeError: injected failure")


def test_the_final_training_job_records_its_artifacts_in_the_store(ctx, store, search_id):
    while jobs := queued_jobs(store, search_id):
        for job in jobs:
            tasks.run_job(ctx, job)
    with store.session_factory() as s:
        final = s.scalars(select(FinalModel)).one()
        assert final.status == "queued" and final.job_id
    assert tasks.run_job(ctx, Job(JobKind.FINAL, final.id, final.job_id)) == tasks.RECORDED_RESULT
    with store.session_factory() as s:
        final = s.scalars(select(FinalModel)).one()
        assert s.get_one(Search, search_id).status == "succeeded"
        stored = {a.kind: a.content for a in s.scalars(select(FinalArtifact))}
    assert final.status == "succeeded" and final.onnx_path is None  # no path on any host's disk
    assert stored == stand_in_final().artifacts
    assert final.metrics == {"test_accuracy": {"background": 0.9, "grasp": 0.5, "dont_grasp": 0.25, "mean": 0.55}}


def test_a_job_function_outside_a_worker_says_where_it_runs(search_id):
    with pytest.raises(RuntimeError, match="inside an RQ worker"):
        tasks.train_candidate(1)


def test_a_heartbeat_that_cannot_reach_the_database_does_not_stop_training(ctx, store, search_id, monkeypatch):
    from sqlalchemy.exc import OperationalError

    def unreachable(*args, **kwargs):
        raise OperationalError("UPDATE candidates", {}, ConnectionRefusedError("connection refused"))

    monkeypatch.setattr(ctx.orchestrator, "beat", unreachable)
    job = queued_jobs(store, search_id)[0]
    assert tasks.run_job(ctx, job) == tasks.RECORDED_RESULT
    assert row(store, job.target_id).status == "succeeded"


def test_an_outcome_that_cannot_be_recorded_fails_the_job_and_its_run(ctx, store, search_id, monkeypatch):
    from sqlalchemy.exc import DataError

    def broken(job, outcome):
        raise DataError("INSERT INTO candidates", {}, ValueError("integer out of range"))

    monkeypatch.setattr(ctx.orchestrator, "finish", broken)
    job = queued_jobs(store, search_id)[0]
    assert tasks.run_job(ctx, job) == job_runner.RECORDING_FAILED
    failed = row(store, job.target_id)
    assert failed.status == "failed" and "recording its outcome failed" in (failed.error or "")
    with store.session_factory() as s:
        from core.db.models import Run

        run = s.get_one(Run, failed.run_id)
    assert run.status == "failed" and "integer out of range" in (run.error or "")


def test_every_line_a_job_logs_carries_its_ids(ctx, store, search_id, monkeypatch):
    import io
    import json
    import logging

    from core.logs import JsonFormatter

    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonFormatter())
    loggers = [logging.getLogger(name) for name in ("worker.tasks", "core.job_runner")]  # the heartbeat, the loop
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)

    def broken_beat(*args: object) -> None:
        raise RuntimeError("database away")

    monkeypatch.setattr(ctx.orchestrator, "beat", broken_beat)  # the heartbeat thread logs its failure
    job = queued_jobs(store, search_id)[0]
    try:
        assert tasks.run_job(ctx, job) == tasks.RECORDED_RESULT
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.removeHandler(handler)
            logger.setLevel(level)
    lines = [json.loads(line) for line in stream.getvalue().splitlines()]
    run_id = row(store, job.target_id).run_id
    assert any("heartbeat" in line["message"] for line in lines), lines
    assert any(line["message"].endswith(tasks.RECORDED_RESULT) for line in lines), lines
    for line in lines:
        assert (line["job_id"], line["candidate_id"], line["search_id"], line["run_id"]) == (
            job.job_id, job.target_id, search_id, run_id), line


def test_a_final_model_file_larger_than_the_store_keeps_fails_the_final_training(ctx, store, search_id, monkeypatch):
    monkeypatch.setattr(ctx.settings, "max_artifact_bytes", 20)  # the stand-in files are 40-odd bytes
    while jobs := queued_jobs(store, search_id):
        for job in jobs:
            tasks.run_job(ctx, job)
    with store.session_factory() as s:
        final = s.scalars(select(FinalModel)).one()
    assert tasks.run_job(ctx, Job(JobKind.FINAL, final.id, final.job_id)) == tasks.RECORDED_ERROR
    with store.session_factory() as s:
        final = s.scalars(select(FinalModel)).one()
        assert final.status == "failed" and s.scalars(select(FinalArtifact)).all() == []
    assert "more than the 20 the store keeps (AFFNAS_MAX_ARTIFACT_BYTES)" in (final.error or "")


def test_a_prune_answer_stops_training_after_that_epoch_and_reports_a_pruned_result(ctx, store, stub,
                                                                                    orchestrator_real):
    sid = make_search(store, flops_multipliers=[1.0], generations=1, children=2, epochs=4, prune=True)
    orchestrator_real.start_search(sid)
    best, hopeless = queued_jobs(store, sid)
    stub.epochs, stub.accuracies = 4, [0.5, 0.6, 0.7, 0.75]  # its result: 0.75, the generation's best
    assert tasks.run_job(ctx, best) == tasks.RECORDED_RESULT
    stub.accuracies = [0.1, 0.2, 0.25, 0.3]  # 0.2 after epoch 2, + 0.15 at most + the slack: short of 0.75
    assert tasks.run_job(ctx, hopeless) == tasks.RECORDED_RESULT
    pruned = row(store, hopeless.target_id)
    assert (pruned.status, pruned.fully_trained, pruned.epochs_run, pruned.progress_epoch) == ("succeeded", False, 2, 2)
    assert (pruned.prune_reason or "").startswith("pruned after epoch 2 of 4"), pruned.prune_reason
    assert pruned.images_trained == 20 and [r["val_accuracy_mean"] for r in pruned.history or []] == [0.1, 0.2]
    trained = row(store, best.target_id)
    assert (trained.prune_reason, trained.fully_trained, trained.epochs_run) == (None, True, 4)
    with store.session_factory() as s:
        final = s.scalars(select(FinalModel).where(FinalModel.run_id == trained.run_id)).one()
    assert final.candidate_id == best.target_id  # the generation closed on its fully trained child
