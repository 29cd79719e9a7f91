"""The simulated trainer (worker.simulated): deterministic made-up results, sleeps that scale with a child's cost,
the heartbeat's callbacks per epoch, and no torch; then whole searches through the real job functions and store."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from sqlalchemy import func, select

from core.datasets.catalog import BUILTIN, DatasetSpec, register_dataset, synthetic_counts
from core.db.models import Candidate, FinalModel, Search
from core.jobs import Job, JobKind, TrainingTask
from core.orchestrator import Orchestrator
from core.queueing import JobQueue, get_queue
from core.recipe import Recipe
from core.settings import Settings
from core.simulated import FINAL_SKIPPED
from search_space.cost import genome_cost
from search_space.genome import Genome
from search_space.space import SearchSpace, minimal_parent
from server.store import Store
from tests.support.planning import make_search
from tests.worker.fixtures import TINY_GENOME
from worker import tasks
from worker.context import SimulatedNotAllowed, WorkerContext, build_trainer
from worker.progress import TrainingCancelled
from worker.simulated import (
    SimulatedFinalTraining,
    SimulatedTrainer,
    SimulationError,
    simulated_scores,
    sleep_seconds,
)
from worker.trainer import Trainer

SYNTHETIC = BUILTIN["synthetic"]
TRAIN_CROPS = synthetic_counts({})["train"]  # type: ignore[index]


def task(genome: Genome, epochs: int = 2, dataset: DatasetSpec = SYNTHETIC, **fields: object) -> TrainingTask:
    """A child's job of ``genome`` under a recipe of ``epochs``; ``fields``: the task's others (rung, resume, ...)."""
    return TrainingTask(job=Job(JobKind.TRAIN, 1, "affnas-cand-1-a0"), search_id=1, run_id=1, genome=genome,
                        dataset=dataset, recipe=Recipe(epochs=epochs), **fields)  # type: ignore[arg-type]


def small() -> Genome:
    return minimal_parent(SearchSpace())


def large() -> Genome:
    return Genome.from_dict(TINY_GENOME)


def trainer(seconds_per_gflop: float = 1e-4, datasets_dir: Path = Path("/nonexistent")) -> SimulatedTrainer:
    return SimulatedTrainer(seconds_per_gflop=seconds_per_gflop, datasets_dir=datasets_dir)


def never() -> bool:
    return False


def test_the_same_genome_gets_the_same_numbers_and_a_larger_network_scores_better() -> None:
    beats: list[tuple[int, float, float | None]] = []
    first = trainer().train_child(task(large()), lambda *beat: beats.append(beat), never)
    again = trainer().train_child(task(large()), lambda *beat: None, never)
    assert first.model_dump(exclude={"train_seconds"}) == again.model_dump(exclude={"train_seconds"})
    assert first.simulated and first.epochs_run == 2 and first.n_train == TRAIN_CROPS
    assert [(e, loss, acc) for e, loss, acc in beats] == [(h.epoch, h.val_loss, h.val_accuracy_mean)
                                                         for h in first.history]
    losses = [h.val_loss for h in first.history]
    assert losses[0] is not None and losses[1] is not None and losses[0] > losses[1]  # it learns: the curve falls
    acc = first.val_accuracy
    assert acc.mean is not None and acc.background is not None and acc.grasp is not None and acc.dont_grasp is not None
    assert first.penalty == pytest.approx(1 - acc.mean)
    assert acc.mean == pytest.approx((acc.background + acc.grasp + acc.dont_grasp) / 3)
    small_flops, large_flops = genome_cost(small()).flops, genome_cost(large()).flops
    # past e^(2 x PERTURBATION / ACCURACY_PER_E_FOLD) = 3.8 times the Flops, no perturbation reverses the order
    assert large_flops > 4 * small_flops
    assert simulated_scores(large(), large_flops).mean_accuracy > simulated_scores(small(), small_flops).mean_accuracy


def test_the_sleep_scales_with_flops_crops_and_epochs() -> None:
    flops = genome_cost(large()).flops
    per_gflop = 0.05 / sleep_seconds(flops, TRAIN_CROPS, 2, 1.0)  # two epochs of the large genome: 0.05 s
    assert sleep_seconds(flops, TRAIN_CROPS, 4, per_gflop) == pytest.approx(0.1)
    assert sleep_seconds(2 * flops, 2 * TRAIN_CROPS, 2, per_gflop) == pytest.approx(0.2)
    for epochs in (2, 8):  # it sleeps at least its duration (a loaded host only adds to it)
        started = time.perf_counter()
        result = trainer(per_gflop).train_child(task(large(), epochs=epochs), lambda *beat: None, never)
        wall = time.perf_counter() - started
        expected = 0.025 * epochs
        assert expected <= result.train_seconds <= wall < expected + 0.5


def test_a_cancel_stops_it_after_the_epoch_and_a_prune_keeps_the_epochs_trained() -> None:
    beats: list[int] = []
    with pytest.raises(TrainingCancelled, match="after epoch 1"):
        trainer().train_child(task(large(), epochs=5), lambda e, *_: beats.append(e), lambda: True)
    assert beats == [1]
    pruned = trainer().train_child(task(large(), epochs=5, keep_checkpoint=True), lambda *beat: None, never,
                                   lambda: "its curve cannot reach the best")
    assert (pruned.epochs_run, pruned.prune_reason, pruned.checkpoint) == (1, "its curve cannot reach the best", None)


def test_a_later_rung_goes_on_from_its_checkpoint_as_one_straight_run_would() -> None:
    straight = trainer().train_child(task(large(), epochs=3), lambda *beat: None, never)
    rung0 = trainer().train_child(TrainingTask(job=Job(JobKind.TRAIN, 1, "j"), search_id=1, run_id=1,
                                               genome=large(), dataset=SYNTHETIC, recipe=Recipe(epochs=3), epochs=1,
                                               keep_checkpoint=True), lambda *beat: None, never)
    beats: list[int] = []
    rung1 = trainer().train_child(task(large(), epochs=3, rung=1, resume=rung0.checkpoint, keep_checkpoint=True),
                                  lambda e, *_: beats.append(e), never)
    assert rung0.epochs_run == 1 and beats == [2, 3]
    assert rung1.model_dump(exclude={"train_seconds"}) == straight.model_dump(exclude={"train_seconds"})
    with pytest.raises(SimulationError, match="the store has none"):
        trainer().train_child(task(large(), rung=1), lambda *beat: None, never)
    with pytest.raises(SimulationError, match="not one the simulated trainer wrote"):
        trainer().train_child(task(large(), rung=1, resume=b"torch weights"), lambda *beat: None, never)


def test_it_never_trains_a_final_model() -> None:
    with pytest.raises(SimulatedFinalTraining, match="trains no final model"):
        trainer().train_final(task(large()), Path("/nonexistent"), lambda *beat: None, never)


def test_a_dataset_on_disk_is_simulated_from_its_catalog_counts_never_its_files(tmp_path: Path) -> None:
    datasets = tmp_path / "datasets"
    files = tmp_path / "umd"
    files.mkdir()
    spec = register_dataset("umd-counted", "umd", files, datasets, stats=({"images": 9, "train": 7, "val": 2,
                                                                            "test": 0}, {}))
    result = trainer(datasets_dir=datasets).train_child(task(large(), epochs=1, dataset=spec), lambda *beat: None,
                                                        never)
    assert (result.n_train, result.n_val) == (7, 2)  # the directory holds no image: none was read
    uncounted = DatasetSpec("uncounted", "umd", files)
    with pytest.raises(SimulationError, match="has not counted them"):
        trainer(datasets_dir=datasets).train_child(task(large(), epochs=1, dataset=uncounted), lambda *beat: None,
                                                   never)


def test_the_worker_builds_it_only_where_it_is_allowed(settings: Settings) -> None:
    with pytest.raises(SimulatedNotAllowed, match="AFFNAS_ALLOW_SIMULATED=true"):
        build_trainer(settings.model_copy(update={"trainer": "simulated"}), threads=1)
    built = build_trainer(settings.model_copy(update={"trainer": "simulated", "allow_simulated": True,
                                                      "simulated_seconds_per_gflop": 0.5}), threads=1)
    assert built == SimulatedTrainer(seconds_per_gflop=0.5, datasets_dir=settings.datasets_dir)


def test_it_loads_no_torch() -> None:
    code = ("import sys, worker.simulated, worker.context, worker.tasks; "
            "assert not [m for m in sys.modules if m == 'torch' or m.startswith('torch.')], 'torch loaded'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


# -- whole searches through the job functions, on PostgreSQL and SQLite ------------------------
def drive_with(trainer_: Trainer, settings: Settings, store: Store, search_id: int) -> list[str]:
    """Every job of the search through :func:`worker.tasks.run_job` with ``trainer_``, until none is queued."""
    orchestrator = Orchestrator(store.session_factory, JobQueue(get_queue(settings)))
    ctx = WorkerContext(settings=settings, orchestrator=orchestrator, worker_name="sim-worker", threads=1,
                        trainer=trainer_)
    orchestrator.start_search(search_id)
    said: list[str] = []
    while True:
        with store.session_factory() as s:
            queued = [Job(JobKind.TRAIN, c.id, c.job_id) for c in s.scalars(select(Candidate).where(
                Candidate.search_id == search_id, Candidate.status == "queued")) if c.job_id]
            queued += [Job(JobKind.FINAL, f.id, f.job_id) for f in s.scalars(select(FinalModel).where(
                FinalModel.status == "queued")) if f.job_id]
        if not queued:
            return said
        said += [tasks.run_job(ctx, job) for job in queued]


def test_a_simulated_search_is_marked_and_ends_without_a_final_training(store: Store, settings: Settings) -> None:
    search_id = make_search(store, generations=2, children=3, epochs=2)
    said = drive_with(trainer(1e-5), settings, store, search_id)
    assert said and set(said) == {tasks.RECORDED_RESULT}
    with store.session_factory() as s:
        search = s.get_one(Search, search_id)
        assert (search.status, search.simulated, search.status_reason) == ("succeeded", True, FINAL_SKIPPED)
        done = s.scalars(select(Candidate).where(Candidate.search_id == search_id,
                                                 Candidate.status.in_(("succeeded", "cached")))).all()
        assert done and all(c.simulated for c in done)
        assert s.scalar(select(func.count()).select_from(FinalModel)) == 0
