"""A finished search as the dashboard, the report and the command-line client see one.

:func:`finished_search` records a search and drives it to the end through the planner, as
workers would, with stand-in results that look like real ones (per-class accuracies that
differ, a learning curve per child) and final models whose metrics are scored by the
worker's own :func:`worker.final.score_predictions` on random masks, with real files: an
overlay PNG drawn by :func:`worker.overlay.save_overlay`, ``metrics.json``, and byte
stand-ins for the weights and the ONNX file (named as such in them). No network is trained.
"""

from __future__ import annotations

import json
import random
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from core import planner
from core.datasets.catalog import BUILTIN
from core.db.models import Candidate, FinalModel, Run
from core.jobs import Job, JobKind
from core.orchestrator import create_search, in_transaction
from core.results import EvaluationResult, FinalTrainingResult
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from tests.support.planning import claim, run_child
from worker.final import read_artifacts, score_predictions
from worker.overlay import save_overlay

FINISHED_SEARCH: dict[str, Any] = {"dataset": "synthetic", "flops_multipliers": [0.25, 1.0], "generations": 3,
                                   "children": 4, "epochs": 3, "seed": 7}
STAND_IN_BYTES = b"a test's stand-in, not a trained network\n"


@dataclass(frozen=True)
class Finished:
    search_id: int
    team_key: str
    team_name: str


def curve_result(session: Session, candidate_id: int) -> EvaluationResult:
    """A child's result that depends on its genome's hash, with a three-epoch learning curve."""
    p = int(session.get_one(Candidate, candidate_id).hash[:8], 16) / 2**32
    acc = {"background": 0.95 - p / 10, "grasp": 0.8 - p / 2, "dont_grasp": 0.7 - p / 2}
    mean = sum(acc.values()) / 3
    history = [{"epoch": e, "train_loss": 1.2 / e + p, "val_loss": 1.0 / e + p,
                "val_accuracy_mean": mean * (0.6 + 0.2 * e) / 1.2} for e in (1, 2, 3)]
    return EvaluationResult(val_accuracy={**acc, "mean": mean}, val_miou=mean - 0.1, val_loss=1 / 3 + p,
                            penalty=1 - mean, epochs_run=3, train_seconds=2.5 + p, history=history)


def final_result(out_dir: Path, seed: int) -> FinalTrainingResult:
    """A final model's outcome: metrics scored on random masks, and its files written under ``out_dir``."""
    rng = np.random.default_rng(seed)
    size = 32
    targets = np.zeros((6, size, size), dtype=np.uint8)
    targets[:, 8:24, 6:14] = 1
    targets[:, 8:24, 14:26] = 2
    noise = rng.random(targets.shape) < 0.15
    preds = np.where(noise, rng.integers(0, 3, targets.shape), targets).astype(np.uint8)
    images = rng.integers(0, 256, (6, size, size, 3), dtype=np.uint8)
    out_dir.mkdir(parents=True, exist_ok=True)
    save_overlay(images, targets, preds, out_dir / "overlay.png")
    history = [{"epoch": e, "train_loss": 1.0 / e, "val_loss": 1.1 / e, "val_accuracy_mean": 0.5 + 0.04 * e}
               for e in range(1, 11)]
    scores = score_predictions(targets, preds)
    int8_preds = np.where(rng.random(targets.shape) < 0.05, rng.integers(0, 3, targets.shape), preds)
    tflite = {  # stand-in figures of a TFLite export (worker.final_tflite writes this block)
        "status": "exported", "fp32_max_abs_diff": 2.5e-7, "checked_inputs": 6, "tflm_test_crops": 6,
        "measured": {"fp32": {"arena_bytes": 181_000 + seed, "flash_bytes": 42_000},
                     "int8": {"arena_bytes": 61_000 + seed, "flash_bytes": 21_000}},
        "predicted": {"peak_ram_bytes": 150_000, "flash_bytes": 41_000, "fp32_arena_bytes": 181_000,
                      "int8_arena_bytes": 61_000},
        "fp32": {"test_accuracy": scores["test_accuracy"]},
        "int8": {"test_accuracy": score_predictions(targets, int8_preds)["test_accuracy"]},
    }
    metrics = {**scores, "epochs_run": 10, "best_epoch": 9, "best_val_loss": 0.12,
               "history": history, "train_seconds": 42.0, "n_train": 60, "n_val": 12, "n_test": 6,
               "dataset": "synthetic", "tflite": tflite}
    metrics = json.loads(json.dumps(metrics, default=float))
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=1), encoding="utf-8")
    (out_dir / "weights.pt").write_bytes(STAND_IN_BYTES)
    (out_dir / "model.onnx").write_bytes(STAND_IN_BYTES)
    (out_dir / "model.tflite").write_bytes(STAND_IN_BYTES)
    (out_dir / "model_int8.tflite").write_bytes(STAND_IN_BYTES)
    return FinalTrainingResult(metrics=metrics, artifacts=read_artifacts(out_dir))


def _finish(session: Session, *, job: Job, result: FinalTrainingResult) -> list[Job]:
    return planner.finish(session, job, result)


def finished_search(store: Store, artifacts_dir: Path, **changes: Any) -> Finished:
    """A new team's search of :data:`FINISHED_SEARCH` with ``changes``, driven to ``succeeded``."""
    factory = store.session_factory
    name = f"lab-{random.randrange(1 << 30)}"
    team, key = store.create_team(name)
    request = SearchRequest(**{**FINISHED_SEARCH, **changes})
    search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    n_final = 0
    while jobs:
        job = jobs.pop(0)
        if job.kind is JobKind.TRAIN:
            with factory() as s:
                outcome = curve_result(s, job.target_id)
            jobs += run_child(factory, job, outcome)
        else:
            assert claim(factory, job), job
            n_final += 1
            result = final_result(artifacts_dir / f"final-{job.target_id}", seed=n_final)
            jobs += in_transaction(factory, partial(_finish, job=job, result=result))
    return Finished(search_id, key, name)


def record_predicted_arena(store: Store, search_id: int, arena_bytes: int) -> list[int]:
    """Record ``arena_bytes`` as the predicted arena of every final model's candidate of the search, as the planner
    records a prediction (so that the measured stand-ins of :func:`final_result` contradict one over the SRAM);
    the ids of the runs whose final models these are."""
    with store.session_factory.begin() as session:
        finals = session.execute(select(FinalModel.run_id, FinalModel.candidate_id)
                                 .join(Run, FinalModel.run_id == Run.id)
                                 .where(Run.search_id == search_id).order_by(Run.id)).all()
        for _, candidate_id in finals:
            session.get_one(Candidate, candidate_id).predicted_arena_bytes = arena_bytes
        return [run_id for run_id, _ in finals]
