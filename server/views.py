"""Rows → frozen API models. Only the repository calls these; routes never see ORM rows."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Row

from core.db.models import Candidate, DeviceProfileRow, FinalModel, Run, Search
from server.schemas import (
    Artifacts,
    CandidateOut,
    FinalOut,
    Progress,
    Recipe,
    RunOut,
    SearchSummary,
    ValAccuracy,
)

API_PREFIX = "/api/v1"
ARTIFACT_FILES: dict[str, str] = {
    "onnx": "model.onnx",
    "overlay": "overlay.png",
    "metrics": "metrics.json",
    "weights": "weights.pt",
}
"""Artifact kind → file name in its URL (``/searches/{id}/runs/{run_id}/<file>``)."""

CandidateLike = Candidate | Row[Any]


def val_accuracy(row: CandidateLike) -> ValAccuracy | None:
    parts = (row.val_acc_background, row.val_acc_grasp, row.val_acc_dont_grasp, row.val_acc_mean)
    if any(p is None for p in parts):
        return None
    background, grasp, dont_grasp, mean = (float(p) for p in parts if p is not None)
    return ValAccuracy(background=background, grasp=grasp, dont_grasp=dont_grasp, mean=mean)


def progress(epoch: int | None, loss: float | None) -> Progress | None:
    return None if epoch is None else Progress(epoch=epoch, loss=loss)


def candidate_out(row: CandidateLike) -> CandidateOut:
    """The API view of a candidate row (an ORM object or a Core row of the candidates table)."""
    return CandidateOut(
        id=row.id, run=row.run_id, generation=row.generation, slot=row.slot, genome=row.genome,
        canonical=row.canonical, hash=row.hash, status=row.status,  # type: ignore[arg-type]
        mutation=row.mutation, flops=row.flops, params=row.params, predicted_latency_s=row.predicted_latency_s,
        flash_bytes=row.flash_bytes, peak_ram_bytes=row.peak_ram_bytes, fits_device=row.fits_device,
        rejection_reason=row.rejection_reason, val_accuracy=val_accuracy(row), val_miou=row.val_miou,
        val_loss=row.val_loss, penalty=row.penalty, epochs_run=row.epochs_run, train_seconds=row.train_seconds,
        worker=row.worker, progress=progress(row.progress_epoch, row.progress_loss), cached_from=row.cached_from_id,
        error=row.error, created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
        heartbeat_at=row.heartbeat_at,
    )


def artifact_urls(search_id: int, run_id: int) -> Artifacts:
    base = f"{API_PREFIX}/searches/{search_id}/runs/{run_id}"
    return Artifacts(**{kind: f"{base}/{name}" for kind, name in ARTIFACT_FILES.items()})


def final_out(row: FinalModel, search_id: int) -> FinalOut:
    done = row.status == "succeeded"
    return FinalOut(
        status=row.status,  # type: ignore[arg-type]
        candidate=row.candidate_id,
        metrics=row.metrics if done else None,
        artifacts=artifact_urls(search_id, row.run_id) if done else None,
        progress=progress(row.progress_epoch, row.progress_loss) if row.status == "running" else None,
        error=row.error,
        finished_at=row.finished_at,
    )


def run_out(
    row: Run,
    device: DeviceProfileRow,
    best: Candidate | None,
    counts: dict[str, int],
    final: FinalModel | None,
) -> RunOut:
    budget_s = row.flops_threshold / 1e6 * device.seconds_per_mflop + device.intercept_s
    return RunOut(
        id=row.id, multiplier=row.multiplier, flops_threshold=row.flops_threshold,
        predicted_latency_budget_s=budget_s, status=row.status,  # type: ignore[arg-type]
        generation=row.generation, best=candidate_out(best) if best is not None else None,
        candidate_counts=counts, final=final_out(final, row.search_id) if final is not None else None,
        error=row.error, created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
    )


def search_summary(row: Search, dataset_name: str, device_name: str) -> SearchSummary:
    recipe = Recipe(**row.recipe)
    return SearchSummary(
        id=row.id, status=row.status,  # type: ignore[arg-type]
        status_reason=row.status_reason, dataset=dataset_name, device=device_name,
        flops_multipliers=list(row.flops_multipliers), base_flops=row.base_flops, generations=row.generations,
        children=row.children, epochs=row.epochs, seed=row.seed, batch_size=recipe.batch_size, lr=recipe.lr,
        patience=recipe.patience, penalty=recipe.penalty, recipe=recipe, search_space=row.search_space,
        created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
    )
