"""Units of queued work, as the planner hands them out and the worker receives them.

A :class:`Job` names one piece of work: training a child (target: the candidate id), a
final training of one of a run's networks (target: the final model id) or measuring a final model on a team's board
(target: the ``board_measurements`` row id), under a job id that is fresh for every
attempt, so a stale job of an earlier attempt can never claim or finish the row.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from core.datasets.catalog import DatasetSpec
from core.recipe import Recipe
from search_space.genome import Genome

MAX_ATTEMPTS = 3
"""Runs of one child (or final training) whose worker died before it is recorded failed."""


class JobKind(StrEnum):
    TRAIN = "train"
    """Train one child of a generation (target: candidate id)."""
    FINAL = "final"
    """Train one of a run's architectures in full (target: final model id; a threshold run has one, its best)."""
    MEASURE = "measure"
    """Measure a final model's ``.tflite`` on a board, by ``affnas board-agent`` (target: measurement id)."""


_JOB_ID_PREFIX: dict[JobKind, str] = {JobKind.TRAIN: "cand", JobKind.FINAL: "final", JobKind.MEASURE: "measure"}


def job_id_for(kind: JobKind, target_id: int, attempt: int, rung: int = 0) -> str:
    """The RQ job id of one attempt: ``affnas-cand-<id>-a<n>``, ``affnas-final-<final model id>-a<n>`` or
    ``affnas-measure-<id>-a<n>``; a child's later rung of successive halving is ``affnas-cand-<id>-r<k>-a<n>``."""
    rung_part = f"-r{rung}" if rung else ""
    return f"affnas-{_JOB_ID_PREFIX[kind]}-{target_id}{rung_part}-a{attempt}"


@dataclass(frozen=True, slots=True)
class Job:
    kind: JobKind
    target_id: int
    job_id: str


@dataclass(frozen=True, slots=True)
class ParentWeights:
    """A child's parent, trained: where an ``inherit`` search's child takes its starting weights from."""

    candidate_id: int
    """The candidate whose checkpoint this is (the parent, or the child the parent's result was cached from)."""
    genome: Genome
    checkpoint: bytes


@dataclass(frozen=True, slots=True)
class TrainingTask:
    """What a worker that claimed a job needs to train: everything else stays in SQL."""

    job: Job
    search_id: int
    run_id: int
    genome: Genome
    dataset: DatasetSpec
    recipe: Recipe
    dataset_snapshot: str | None = None
    """The dataset's fingerprint the search recorded (:mod:`core.datasets.snapshot`); ``None``: not checked."""
    epochs: int | None = None
    """A child's epochs in all, up to which this job trains (a halving rung's); ``None``: the recipe's."""
    rung: int = 0
    """A child's rung of successive halving (0: the first, or full fidelity)."""
    resume: bytes | None = None
    """The child's checkpoint after its previous rung; a job of rung > 0 without it fails."""
    parent: ParentWeights | None = None
    """Under weight inheritance, the trained parent to start from (``None``: fresh weights)."""
    keep_checkpoint: bool = False
    """Whether the result carries the checkpoint after the last epoch (halving, inheritance)."""
    final_id: int | None = None
    """A final training's final model id (``None`` for a child)."""


@dataclass(frozen=True, slots=True)
class EpochProgress:
    """What a training job's heartbeat reports after an epoch: the epoch, its validation loss, and the learning
    curve so far (the mean validation accuracy after each epoch, epoch 1 first; ``None`` where undefined)."""

    epoch: int
    loss: float
    val_accuracy: tuple[float | None, ...] = ()

    def after(self, epoch: int, loss: float, val_accuracy: float | None) -> EpochProgress:
        """The progress after ``epoch``: this curve up to the epoch before (``None`` for epochs it does not know,
        a resumed rung's earlier ones), then ``val_accuracy``."""
        known = self.val_accuracy[:epoch - 1]
        return EpochProgress(epoch, loss, (*known, *(None,) * (epoch - 1 - len(known)), val_accuracy))


@dataclass(frozen=True, slots=True)
class Liveness:
    """A heartbeat's answer: whether the job still owns its row, whether its search was cancelled, and why a child
    should stop after the epoch it reported, keeping the result of the epochs it trained (learning-curve pruning;
    ``None``: go on)."""

    owned: bool
    cancelled: bool
    prune_reason: str | None = None

    @property
    def should_stop(self) -> bool:
        return not self.owned or self.cancelled


@dataclass(frozen=True, slots=True)
class StaleJob:
    """A running job whose heartbeat stopped: its worker is presumed dead."""

    job: Job
    attempts: int
    """Attempts made before this one (0 for the first)."""
    worker: str | None
    search_id: int


@dataclass(frozen=True, slots=True)
class MeasureTask:
    """What a board agent that claimed a measurement needs: the ``.tflite`` file's bytes and what it is."""

    job: Job
    search_id: int
    run_id: int
    precision: str
    """``fp32`` or ``int8``."""
    file_name: str
    content: bytes


def cancelled_during(kind: JobKind) -> str:
    """The error recorded for a job that its search's cancel stopped mid-training."""
    return "cancelled during training" if kind is JobKind.TRAIN else "cancelled during final training"
