"""The worker refuses a dataset whose files are not the snapshot its search recorded (real store and queue).

As in tests/worker/test_tasks.py, :func:`worker.tasks.run_job` runs in-process against the
real PostgreSQL (and SQLite) store and a real Redis queue with the training step replaced by
:class:`StubTrainer`; the dataset is a real ``folder`` tree on disk, fingerprinted by the
"API" (its own cache directory, as on another machine) when the search is recorded.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from sqlalchemy import select

from core.datasets import snapshot as snap
from core.datasets.catalog import DatasetSpec
from core.db.models import Candidate, FinalModel, Run, Search
from core.jobs import Job, JobKind
from core.orchestrator import Orchestrator, create_search
from core.queueing import JobQueue, get_queue
from core.settings import Settings
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from tests.support.doubles import StubTrainer
from tests.worker.fixtures import write_folder
from worker import tasks
from worker.context import WorkerContext

MISMATCH = "core.datasets.snapshot.SnapshotMismatch: the worker's copy of dataset pairs"


@pytest.fixture
def orchestrator_real(store: Store, settings: Settings) -> Orchestrator:
    return Orchestrator(store.session_factory, JobQueue(get_queue(settings)))


@pytest.fixture
def stub() -> StubTrainer:
    return StubTrainer(epochs=1)


@pytest.fixture
def ctx(settings: Settings, orchestrator_real: Orchestrator, stub: StubTrainer) -> WorkerContext:
    worker_settings = settings.model_copy(update={"heartbeat_s": 0.05, "data_dir": settings.data_dir / "worker"})
    return WorkerContext(settings=worker_settings, orchestrator=orchestrator_real, worker_name="stub-worker",
                         threads=1, trainer=stub)


@pytest.fixture
def dataset(tmp_path: Path) -> DatasetSpec:
    return DatasetSpec("pairs", "folder", write_folder(tmp_path / "pairs"))


@pytest.fixture
def search_id(store: Store, orchestrator_real: Orchestrator, dataset: DatasetSpec, tmp_path: Path,
              monkeypatch: pytest.MonkeyPatch) -> int:
    """A search on ``dataset`` whose snapshot the "API" recorded; started (generation 1 queued)."""
    team, _ = store.create_team(f"snapshot-{random.randrange(1 << 30)}")
    request = SearchRequest(dataset="synthetic", flops_multipliers=[1.0], generations=1, children=2, epochs=1)
    recorded = snap.dataset_snapshot(dataset, tmp_path / "api-cache")
    monkeypatch.setattr(snap, "_memo", {})  # the worker is another process
    sid = create_search(store.session_factory, new_search(team.id, request, dataset, STM32F746G_DISCO,
                                                          request.resolved_space(), dataset_snapshot=recorded))
    orchestrator_real.start_search(sid)
    return sid


def queued(store: Store, search_id: int) -> list[Job]:
    with store.session_factory() as s:
        children = s.scalars(select(Candidate).where(Candidate.search_id == search_id, Candidate.status == "queued")
                             .order_by(Candidate.id)).all()
        finals = s.scalars(select(FinalModel).join(Run, FinalModel.run_id == Run.id)
                           .where(Run.search_id == search_id, FinalModel.status == "queued")).all()
        return ([Job(JobKind.TRAIN, c.id, c.job_id) for c in children if c.job_id]
                + [Job(JobKind.FINAL, f.id, f.job_id) for f in finals if f.job_id])


def run_all(ctx: WorkerContext, store: Store, search_id: int) -> list[str]:
    words = []
    while jobs := queued(store, search_id):
        words += [tasks.run_job(ctx, job) for job in jobs]
    return words


def test_an_unchanged_copy_trains_and_is_hashed_once_per_process(ctx, store, search_id, stub):
    hashed = snap.hashes_in_process
    assert run_all(ctx, store, search_id) == [tasks.RECORDED_RESULT] * 3  # two children, then the final
    assert snap.hashes_in_process == hashed + 1  # three jobs, one hash: the others matched the stamp
    with store.session_factory() as s:
        search = s.get_one(Search, search_id)
        assert search.status == "succeeded" and search.dataset_snapshot
    assert [t.job.kind for t in stub.calls] == [JobKind.TRAIN, JobKind.TRAIN, JobKind.FINAL]
    assert {t.dataset_snapshot for t in stub.calls} == {search.dataset_snapshot}


def test_a_copy_changed_after_submission_fails_every_child_with_the_reason(ctx, store, search_id, stub, dataset):
    assert dataset.path is not None
    (dataset.path / "masks" / "img2.png").write_bytes(b"not the mask the search recorded")
    assert run_all(ctx, store, search_id) == [tasks.RECORDED_ERROR] * 2
    assert stub.calls == []  # nothing trained on the other data
    with store.session_factory() as s:
        search = s.get_one(Search, search_id)
        children = s.scalars(select(Candidate).where(Candidate.search_id == search_id)).all()
        run = s.scalars(select(Run).where(Run.search_id == search_id)).one()
        assert s.scalars(select(FinalModel)).all() == []
    assert {c.status for c in children} == {"failed"}
    for child in children:
        assert child.error and child.error.startswith(MISMATCH)
        assert f"does not match the snapshot the search recorded ({search.dataset_snapshot}); sync the files" \
            in child.error
    assert run.status == "failed" and run.error and f"every child failed ({MISMATCH}" in run.error
    assert search.status == "failed" and MISMATCH in (search.status_reason or "")
    assert queued(store, search_id) == []  # nothing is retried: the search has ended


def test_a_final_training_refuses_a_copy_changed_after_its_children(ctx, store, search_id, stub, dataset):
    children = queued(store, search_id)
    assert [tasks.run_job(ctx, job) for job in children] == [tasks.RECORDED_RESULT] * 2
    assert dataset.path is not None
    (dataset.path / "images" / "img0.png").unlink()
    (final_job,) = queued(store, search_id)
    assert final_job.kind is JobKind.FINAL
    assert tasks.run_job(ctx, final_job) == tasks.RECORDED_ERROR
    with store.session_factory() as s:
        final = s.scalars(select(FinalModel)).one()
        run = s.get_one(Run, final.run_id)
    assert final.status == "failed" and (final.error or "").startswith(MISMATCH)
    assert run.status == "failed" and (run.error or "").startswith(f"final training: {MISMATCH}")
    assert len(stub.calls) == 2


def test_a_search_without_a_recorded_snapshot_is_not_checked(ctx, store, orchestrator_real, tmp_path, stub):
    from tests.support.planning import make_search

    sid = make_search(store, flops_multipliers=[1.0], generations=1, children=2)
    orchestrator_real.start_search(sid)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).dataset_snapshot is None
    assert set(run_all(ctx, store, sid)) == {tasks.RECORDED_RESULT}
