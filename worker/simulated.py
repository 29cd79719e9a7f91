"""The simulated trainer (``AFFNAS_TRAINER=simulated``): sleeps as long as a child's cost says, makes its result up.

For benchmarks of the orchestration only (the planner, the reconciler, Redis and the API
under many workers): it trains nothing and reads no dataset file, so dozens of worker
processes share a couple of cores. ``affnas worker`` refuses it unless
``AFFNAS_ALLOW_SIMULATED=true`` (:func:`core.settings.simulated_refusal`), and every result it
returns says ``simulated`` (the store marks the candidate and its search: :mod:`core.simulated`).

- **How long:** a child's training cost is its Flops (:func:`search_space.cost.genome_cost`,
  pure counting) × its dataset's training crops × epochs; each epoch sleeps that epoch's
  share times ``AFFNAS_SIMULATED_SECONDS_PER_GFLOP`` per 10^9 Flops, then beats the heartbeat
  through the same callbacks :class:`worker.trainer.TorchTrainer` calls, and stops on a cancel
  or a pruning decision as real training does.
- **What it scores:** a smooth function of log Flops (larger networks score better, with
  diminishing returns) plus a perturbation seeded by the genome's hash: the same genome gets
  the same numbers, in any process, on any machine. The learning curve rises towards that
  score epoch by epoch (the validation loss falls), so learning-curve pruning and successive
  halving have curves to act on.
- **Checkpoints:** where a job keeps one (halving, inheritance) it is a few bytes of JSON
  saying how many epochs were simulated, so a later rung goes on from there; no weights
  are inherited.
- **Final training:** never; a simulated search ends without one, and a final job that reaches
  this trainer fails with :class:`SimulatedFinalTraining`.

The training crops of a ``synthetic`` dataset follow from its options; another dataset's are
the counts its catalog manifest on this worker recorded (``affnas dataset add --check``, or an upload).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from core.datasets.catalog import MANIFEST, CatalogError, DatasetSpec, read_entry, synthetic_counts
from core.jobs import TrainingTask
from core.results import EpochRecord, EvaluationResult, FinalTrainingResult, ValAccuracy
from search_space.cost import genome_cost
from search_space.genome import Genome
from worker.progress import EpochCallback, ShouldPrune, ShouldStop, TrainingCancelled

GFLOP = 1e9
REFERENCE_FLOPS = 13_400_000
"""The paper's base threshold (multiplier 1): a network of this size scores :data:`REFERENCE_ACCURACY`."""
REFERENCE_ACCURACY = 0.55
ACCURACY_PER_E_FOLD = 0.06
"""How much the mean accuracy grows when the Flops grow e-fold."""
PERTURBATION = 0.04
"""Half-width of the genome-seeded perturbation of the mean accuracy."""
EPOCHS_TO_LEARN = 2.0
"""The learning curve's time constant, epochs: after it, 63 % of the way from chance to the final score."""
CHANCE = 1 / 3
CHECKPOINT_FORMAT = "affnas-simulated-checkpoint"


class SimulationError(ValueError):
    """The simulated trainer cannot simulate this job (the message says why)."""


class SimulatedFinalTraining(RuntimeError):
    """A final training reached the simulated trainer: a simulated search never has one to train."""


@dataclass(frozen=True, slots=True)
class SimulatedScores:
    """A genome's made-up scores after its full training: the mean accuracy and validation loss it tends to."""

    mean_accuracy: float
    val_loss: float

    def at(self, epoch: int) -> tuple[float, float]:
        """(mean accuracy, validation loss) after ``epoch`` epochs: from chance towards the final scores."""
        left = math.exp(-epoch / EPOCHS_TO_LEARN)
        accuracy = self.mean_accuracy + (CHANCE - self.mean_accuracy) * left
        return accuracy, self.val_loss * (1 + left)


def simulated_scores(genome: Genome, flops: int) -> SimulatedScores:
    """The scores ``genome`` (of ``flops``) tends to: a smooth function of log Flops plus a hash-seeded shift."""
    digest = hashlib.sha256(f"affnas-simulated/{genome.hash()}".encode()).digest()
    shift = (int.from_bytes(digest[:8], "big") / 2**64 * 2 - 1) * PERTURBATION
    accuracy = REFERENCE_ACCURACY + ACCURACY_PER_E_FOLD * math.log(max(flops, 1) / REFERENCE_FLOPS) + shift
    accuracy = min(0.95, max(CHANCE + 0.01, accuracy))
    return SimulatedScores(mean_accuracy=accuracy, val_loss=1.2 * (1 - accuracy))


def training_crops(spec: DatasetSpec, datasets_dir: Path) -> tuple[int, int]:
    """(training crops, validation crops) of ``spec``, without reading its files: SimulationError if not counted."""
    if spec.kind == "synthetic":
        counts = synthetic_counts(spec.options)
    else:
        try:
            counts = read_entry(datasets_dir / spec.name).counts if (datasets_dir / spec.name / MANIFEST).is_file() \
                else None
        except CatalogError:
            counts = None
    if not counts or not counts.get("train"):
        raise SimulationError(f"the simulated trainer needs the training crops of dataset {spec.name}, and this "
                              f"worker's catalog ({datasets_dir}) has not counted them: register it with `affnas "
                              "dataset add --check`, or simulate a synthetic dataset")
    return int(counts["train"]), int(counts.get("val", 0))


def sleep_seconds(flops: int, crops: int, epochs: int, seconds_per_gflop: float) -> float:
    """How long ``epochs`` epochs of a ``flops`` network over ``crops`` training crops take, simulated."""
    return flops * crops * epochs / GFLOP * seconds_per_gflop


@dataclass(frozen=True, slots=True)
class SimulatedTrainer:
    """A :class:`worker.trainer.Trainer` that trains nothing (see the module's text)."""

    seconds_per_gflop: float
    datasets_dir: Path
    """The worker's catalog: where a dataset other than ``synthetic`` has its counted crops."""

    def train_child(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop,
                    should_prune: ShouldPrune | None = None) -> EvaluationResult:
        crops, val_crops = training_crops(task.dataset, self.datasets_dir)
        flops = genome_cost(task.genome).flops
        scores = simulated_scores(task.genome, flops)
        first, seconds = _resumed(task)
        epochs = task.epochs or task.recipe.epochs
        per_epoch_s = sleep_seconds(flops, crops, 1, self.seconds_per_gflop)
        history = [_record(scores, epoch) for epoch in range(1, first + 1)]  # an earlier rung's, as it was
        prune_reason: str | None = None
        for epoch in range(first + 1, epochs + 1):
            started = time.perf_counter()
            time.sleep(per_epoch_s)
            seconds += time.perf_counter() - started
            history.append(_record(scores, epoch))
            accuracy, loss = scores.at(epoch)
            on_epoch(epoch, loss, accuracy)
            if should_stop():
                raise TrainingCancelled(f"cancelled after epoch {epoch}")
            if should_prune is not None and (prune_reason := should_prune()) is not None:
                break
        last = history[-1].epoch if history else first
        return _result(task, scores, last, seconds, crops, val_crops, history, prune_reason)

    def train_final(
        self, task: TrainingTask, out_dir: Path, on_epoch: EpochCallback, should_stop: ShouldStop
    ) -> FinalTrainingResult:
        raise SimulatedFinalTraining(
            f"final model {task.final_id} of search {task.search_id}: the simulated trainer trains no final model "
            "(a search with simulated results ends without one); train it with AFFNAS_TRAINER=torch")


def _record(scores: SimulatedScores, epoch: int) -> EpochRecord:
    accuracy, loss = scores.at(epoch)
    return EpochRecord(epoch=epoch, train_loss=0.9 * loss, val_loss=loss, val_accuracy_mean=accuracy)


def _resumed(task: TrainingTask) -> tuple[int, float]:
    """(epochs already simulated, their seconds) of a later rung's job, from its checkpoint; (0, 0.0) otherwise."""
    if not task.rung:
        return 0, 0.0
    if task.resume is None:
        raise SimulationError(f"rung {task.rung} goes on from the child's checkpoint of rung {task.rung - 1}, "
                              "and the store has none")
    try:
        data = json.loads(task.resume)
        if data.get("format") != CHECKPOINT_FORMAT or data.get("genome") != task.genome.hash():
            raise ValueError("not this genome's simulated checkpoint")
        return int(data["epochs"]), float(data["train_seconds"])
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SimulationError(f"the child's checkpoint is not one the simulated trainer wrote ({exc})") from None


def _result(task: TrainingTask, scores: SimulatedScores, epochs_run: int, seconds: float, crops: int, val_crops: int,
            history: list[EpochRecord], prune_reason: str | None) -> EvaluationResult:
    mean, loss = scores.at(epochs_run)
    spread = 0.3 * (1 - mean)  # background easy, grasp hard; their mean is the mean
    accuracy = ValAccuracy(background=min(1.0, mean + spread), grasp=max(0.0, mean - spread), dont_grasp=mean,
                           mean=mean)
    penalty = loss if task.recipe.penalty == "val_loss" else 1 - mean
    checkpoint = json.dumps({"format": CHECKPOINT_FORMAT, "genome": task.genome.hash(), "epochs": epochs_run,
                             "train_seconds": seconds}).encode()
    return EvaluationResult(
        val_accuracy=accuracy, val_miou=0.8 * mean, val_loss=loss, penalty=penalty, epochs_run=epochs_run,
        train_seconds=seconds, best_epoch=epochs_run, n_train=crops, n_val=val_crops, history=history,
        prune_reason=prune_reason, simulated=True,
        checkpoint=checkpoint if task.keep_checkpoint and prune_reason is None else None,
    )
