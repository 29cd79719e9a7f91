"""The training step as the job functions see it: a :class:`Trainer`, and the real one, :class:`TorchTrainer`.

The job functions (:mod:`worker.tasks`) claim, beat and report; what trains is a
``Trainer``. :class:`TorchTrainer` is the real one (PyTorch, imported when it first
trains); :class:`worker.simulated.SimulatedTrainer` makes results up for benchmarks of the
orchestration only (``AFFNAS_TRAINER=simulated``, :func:`worker.context.build_trainer`); tests of
the job functions put a stub in its place. This module is torch-free.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from core.jobs import TrainingTask
from core.results import EvaluationResult, FinalTrainingResult
from worker.progress import EpochCallback, ShouldPrune, ShouldStop


class MissingCheckpoint(RuntimeError):
    """A halving child's later rung was claimed, but its checkpoint of the rung before is not in the store."""


class Trainer(Protocol):
    def train_child(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop,
                    should_prune: ShouldPrune | None = None) -> EvaluationResult:
        """Train ``task.genome`` as a search trains a child and score it on the validation split (a reason from
        ``should_prune`` after an epoch stops it there: the result is of the epochs trained, marked pruned)."""
        ...

    def train_final(
        self, task: TrainingTask, out_dir: Path, on_epoch: EpochCallback, should_stop: ShouldStop
    ) -> FinalTrainingResult:
        """Train a run's best genome in full, score it on the test split, write its artifacts to ``out_dir``."""
        ...


@dataclass(frozen=True, slots=True)
class TorchTrainer:
    """The worker's real training: :func:`worker.training.evaluate` and :func:`worker.final.train_final_model`."""

    cache_dir: Path
    """Preprocessed dataset arrays (built once per host, memory-mapped by every worker)."""
    threads: int

    def train_child(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop,
                    should_prune: ShouldPrune | None = None) -> EvaluationResult:
        from worker import training

        if task.rung and task.resume is None:
            raise MissingCheckpoint(f"rung {task.rung} goes on from the child's checkpoint of rung {task.rung - 1}, "
                                    f"and the store has none")
        return training.evaluate(task.genome, task.dataset, task.recipe, cache_dir=self.cache_dir,
                                 threads=self.threads, progress=on_epoch, should_stop=should_stop,
                                 should_prune=should_prune, epochs=task.epochs, resume=task.resume, parent=task.parent,
                                 keep_checkpoint=task.keep_checkpoint, proxies=True)

    def train_final(
        self, task: TrainingTask, out_dir: Path, on_epoch: EpochCallback, should_stop: ShouldStop
    ) -> FinalTrainingResult:
        from worker import final

        return final.train_final_model(task.genome, task.dataset, task.recipe, out_dir, cache_dir=self.cache_dir,
                                       threads=self.threads, progress=on_epoch, should_stop=should_stop)
