"""Driving the planner as workers would, with stand-in results (no training): for the core's tests.

:func:`make_search` records a small search through the orchestrator; :func:`run_child` and
:func:`run_final` claim a job and finish it as a worker does; :func:`drive` does that for
every job until the search has nothing left to do.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.artifacts import ARTIFACT_FILES
from core.datasets.catalog import BUILTIN
from core.db.models import Candidate
from core.jobs import Job, JobKind
from core.orchestrator import create_search, in_transaction
from core.results import EvaluationResult, Failure, FinalTrainingResult
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search

SMALL_SEARCH: dict[str, Any] = {"dataset": "synthetic", "flops_multipliers": [0.25, 1.0], "generations": 2,
                                "children": 3, "epochs": 1, "seed": 5}


def make_search(store: Store, **changes: Any) -> int:
    """A new team's search of :data:`SMALL_SEARCH` with ``changes``, recorded (``queued``, not started)."""
    team, _ = store.create_team(f"planner-{random.randrange(1 << 30)}")
    request = SearchRequest(**{**SMALL_SEARCH, **changes})
    return create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"], STM32F746G_DISCO,
                                                           request.resolved_space()))


def stand_in_result(penalty: float) -> EvaluationResult:
    """A child's result whose penalty is ``penalty`` (accuracy ``1 - penalty`` on every class)."""
    acc = 1.0 - penalty
    return EvaluationResult(val_accuracy={"background": acc, "grasp": acc, "dont_grasp": acc, "mean": acc},
                            val_miou=acc, val_loss=penalty, penalty=penalty, epochs_run=1, train_seconds=0.5,
                            history=[{"epoch": 1, "train_loss": 2 * penalty, "val_loss": penalty,
                                      "val_accuracy_mean": acc}])


def stand_in_final() -> FinalTrainingResult:
    """A final training's outcome with fixed metrics and stand-in artifact bytes (named as such in them)."""
    return FinalTrainingResult(
        metrics={"test_accuracy": {"background": 0.9, "grasp": 0.5, "dont_grasp": 0.25, "mean": 0.55}},
        artifacts={kind: f"stand-in {kind} of a test, not a trained network".encode() for kind in ARTIFACT_FILES},
    )


def claim(factory: sessionmaker[Session], job: Job, worker: str = "test-worker") -> bool:
    return in_transaction(factory, lambda s: planner.claim(s, job, worker)) is not None


def run_child(
    factory: sessionmaker[Session], job: Job, outcome: float | EvaluationResult | Failure, worker: str = "test-worker"
) -> list[Job]:
    """What a worker does for one child: claim, then finish with ``outcome`` (a bare number: that penalty)."""
    assert claim(factory, job, worker), job
    result = stand_in_result(outcome) if isinstance(outcome, float | int) else outcome
    return in_transaction(factory, lambda s: planner.finish(s, job, result))


def run_final(factory: sessionmaker[Session], job: Job, worker: str = "test-worker",
              result: FinalTrainingResult | None = None) -> list[Job]:
    assert claim(factory, job, worker), job
    outcome = result or stand_in_final()
    return in_transaction(factory, lambda s: planner.finish(s, job, outcome))


def drive(
    factory: sessionmaker[Session], search_id: int, result: Callable[[Session, int], EvaluationResult],
    worker: str = "test-worker", final: FinalTrainingResult | None = None,
) -> list[Job]:
    """Start the search, then claim and finish every job it hands out (finals included) until none is left.

    ``result(session, candidate_id)`` is each child's result; ``final`` every final model's
    (default :func:`stand_in_final`). Returns the board measurement
    jobs it handed out (a search with ``measure_on_board``), not run: a board agent's.
    """
    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    measure: list[Job] = []
    while jobs:
        job = jobs.pop(0)
        if job.kind is JobKind.TRAIN:
            with factory() as s:
                outcome = result(s, job.target_id)
            jobs += run_child(factory, job, outcome, worker)
        elif job.kind is JobKind.FINAL:
            jobs += run_final(factory, job, worker=worker, result=final)
        else:
            measure.append(job)
    return measure


PINNED_WORKER = "pin-worker"
PINNED_SEARCH: dict[str, Any] = {"dataset": "synthetic", "flops_multipliers": [0.25, 1.0], "generations": 4,
                                 "children": 4, "epochs": 2, "seed": 11, "constraints": ["latency"]}
"""The search whose genomes and API answers are pinned (``tests/core/golden``, ``tests/server/api/golden``), judged
by Flops alone as the paper's (and every search before memory constraints) was."""


def hashed_result(session: Session, candidate_id: int) -> EvaluationResult:
    """A stand-in result that depends on the child's genome only (its penalty is a function of the hash)."""
    p = int(session.get_one(Candidate, candidate_id).hash[:8], 16) / 2**32
    acc = {"background": 1 - p / 2, "grasp": 1 - p, "dont_grasp": 1 - 1.5 * p, "mean": 1 - p}
    return EvaluationResult(val_accuracy=acc, val_miou=1 - p, val_loss=2 * p, penalty=p, epochs_run=2,
                            train_seconds=1.25)
