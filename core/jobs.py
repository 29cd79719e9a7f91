"""Units of queued work, as the planner hands them out and the worker receives them.

A :class:`Job` names one piece of work: training a child (target: the candidate id) or a
run's final training (target: the run id), under a job id that is fresh for every
attempt, so a stale job of an earlier attempt can never claim or finish the row.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from core.catalog import DatasetSpec
from core.recipe import Recipe
from search_space.genome import Genome

MAX_ATTEMPTS = 3
"""Runs of one child (or final training) whose worker died before it is recorded failed."""


class JobKind(StrEnum):
    TRAIN = "train"
    """Train one child of a generation (target: candidate id)."""
    FINAL = "final"
    """Train a run's best architecture in full (target: run id)."""


def job_id_for(kind: JobKind, target_id: int, attempt: int) -> str:
    """The RQ job id of one attempt: ``affnas-cand-<id>-a<n>`` or ``affnas-final-<run>-a<n>``."""
    prefix = "cand" if kind is JobKind.TRAIN else "final"
    return f"affnas-{prefix}-{target_id}-a{attempt}"


@dataclass(frozen=True, slots=True)
class Job:
    kind: JobKind
    target_id: int
    job_id: str


@dataclass(frozen=True, slots=True)
class TrainingTask:
    """What a worker that claimed a job needs to train: everything else stays in SQL."""

    job: Job
    search_id: int
    run_id: int
    genome: Genome
    dataset: DatasetSpec
    recipe: Recipe


@dataclass(frozen=True, slots=True)
class Liveness:
    """A heartbeat's answer: whether the job still owns its row, and whether its search was cancelled."""

    owned: bool
    cancelled: bool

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


def cancelled_during(kind: JobKind) -> str:
    """The error recorded for a job that its search's cancel stopped mid-training."""
    return "cancelled during training" if kind is JobKind.TRAIN else "cancelled during final training"
