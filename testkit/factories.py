"""Rows the orchestrator would write (generations, candidates, final models), for API tests."""

from __future__ import annotations

import random
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import insert, select
from sqlalchemy.orm import Session, sessionmaker

from core.artifacts import sha256_hex
from core.db.models import Candidate, FinalArtifact, FinalModel, Generation, Run
from search_space.cost import genome_cost
from search_space.devices import STM32F746G_DISCO
from search_space.space import random_genome

STATUS_CYCLE = ("succeeded", "succeeded", "failed", "rejected", "cached", "queued", "running")


def candidate_rows(
    search_id: int, run_id: int, generation_id: int, generation: int, n: int, rng: random.Random, first_slot: int = 0
) -> list[dict[str, Any]]:
    """``n`` candidate rows with real genomes and costs, statuses cycling through STATUS_CYCLE."""
    base = datetime(2026, 1, 1, tzinfo=UTC)
    rows = []
    for i in range(n):
        genome = random_genome(rng)
        cost = genome_cost(genome)
        status = STATUS_CYCLE[i % len(STATUS_CYCLE)]
        trained = status in ("succeeded", "cached")
        accs = [rng.random() for _ in range(3)]
        mean = sum(accs) / 3
        rows.append({
            "search_id": search_id, "run_id": run_id, "generation_id": generation_id, "generation": generation,
            "slot": None if status == "rejected" else first_slot + i, "genome": genome.to_dict(),
            "canonical": genome.canonical(), "hash": genome.hash(), "mutation": "expand_filters of block 0",
            "status": status, "flops": cost.flops, "params": cost.params,
            "predicted_latency_s": STM32F746G_DISCO.predicted_latency_s(cost.flops),
            "flash_bytes": cost.flash_bytes, "peak_ram_bytes": cost.peak_ram_bytes,
            "fits_device": STM32F746G_DISCO.fits(cost),
            "rejection_reason": "over the Flops threshold" if status == "rejected" else None,
            "val_acc_background": accs[0] if trained else None, "val_acc_grasp": accs[1] if trained else None,
            "val_acc_dont_grasp": accs[2] if trained else None, "val_acc_mean": mean if trained else None,
            "val_miou": mean / 2 if trained else None, "val_loss": rng.uniform(0.1, 2) if trained else None,
            "penalty": 1 - mean if trained else None, "epochs_run": 3 if trained else None,
            "train_seconds": rng.uniform(1, 100) if trained else None,
            "worker": "worker-1" if status != "queued" else None,
            "progress_epoch": 1 if status == "running" else None, "progress_loss": 0.5 if status == "running" else None,
            "error": "boom" if status == "failed" else None,
            "created_at": base + timedelta(seconds=rng.randint(0, 10_000)),
        })
    return rows


def add_generation(
    factory: sessionmaker[Session], run_id: int, index: int, n: int, seed: int = 0
) -> list[int]:
    """Insert generation ``index`` of ``run_id`` with ``n`` candidates; their ids."""
    rng = random.Random(seed * 1000 + index)
    with factory.begin() as session:
        run = session.get_one(Run, run_id)
        generation = Generation(run_id=run_id, index=index, status="open", attempts=n)
        session.add(generation)
        session.flush()
        rows = candidate_rows(run.search_id, run_id, generation.id, index, n, rng)
        ids = session.scalars(insert(Candidate).returning(Candidate.id), rows).all()
        return list(ids)


def add_final(factory: sessionmaker[Session], run_id: int, status: str, files: dict[str, str] | None = None,
              artifacts: dict[str, bytes] | None = None, metrics: dict[str, Any] | None = None,
              predicted: dict[str, int] | None = None) -> int:
    """A final_models row for ``run_id`` on its first succeeded candidate; that candidate's id.

    ``artifacts``: files kept in the store (as the planner records them); ``files``: paths on disk,
    as final models recorded before the store kept artifacts have them; ``metrics``: what the worker
    reported (default: a test accuracy and F_beta^w, no TFLite export); ``predicted``: the candidate's
    ``predicted_arena_bytes`` and ``predicted_tflite_bytes`` as the planner records them (default: none recorded).
    """
    with factory.begin() as session:
        candidate_id = session.scalar(
            select(Candidate.id).where(Candidate.run_id == run_id, Candidate.status == "succeeded").limit(1)
        )
        assert candidate_id is not None, "add_generation first"
        for name, value in (predicted or {}).items():
            setattr(session.get_one(Candidate, candidate_id), name, value)
        files = files or {}
        session.add(FinalModel(
            run_id=run_id, candidate_id=candidate_id, status=status,
            metrics=(metrics or {"test_accuracy": {"mean": 0.8}, "f_beta_w": 0.7}) if status == "succeeded" else None,
            onnx_path=files.get("onnx"), overlay_path=files.get("overlay"), metrics_path=files.get("metrics"),
            weights_path=files.get("weights"),
        ))
        session.flush()
        final_id = session.scalars(select(FinalModel.id).where(FinalModel.run_id == run_id)).one()
        session.add_all(FinalArtifact(final_model_id=final_id, kind=kind, size_bytes=len(content),
                                      sha256=sha256_hex(content), content=content)
                        for kind, content in (artifacts or {}).items())
        return candidate_id
