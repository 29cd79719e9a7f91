"""Request and response bodies of the HTTP API (CONTRACT §4), with units in every description."""

from __future__ import annotations

import math
from datetime import datetime
from typing import Any, Generic, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, field_validator

from search_space.devices import BASE_FLOPS, DEFAULT_DEVICE, DEVICES, MAX_MULTIPLIER, MIN_MULTIPLIER, PAPER_MULTIPLIERS
from search_space.space import SearchSpace

SearchStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
CandidateStatus = Literal["queued", "running", "succeeded", "failed", "rejected", "cached"]
Penalty = Literal["accuracy", "val_loss"]

MAX_GENERATIONS = 1000
MAX_CHILDREN = 256
MAX_EPOCHS = 1000
MAX_MULTIPLIERS = 32
MAX_BASE_FLOPS = 10**13
MAX_SEED = 2**32 - 1
DEFAULT_BATCH_SIZE = 64
DEFAULT_LR = 0.001
DEFAULT_PATIENCE = 3
DEFAULT_PENALTY: Penalty = "accuracy"
VAL_FRACTION = 0.15
"""Share of the training images held out for validation (fixed for every search)."""
DEFAULT_FINAL_EPOCHS = 100
MAX_FINAL_EPOCHS = 1000

FLOPS_TEXT = "Flops (2 × MAC of every convolution)"
T = TypeVar("T")


class _Out(BaseModel):
    model_config = ConfigDict(frozen=True)


# -- requests -----------------------------------------------------------------------------
class SearchRequest(BaseModel):
    """A search to submit: one run per Flops multiplier, each a (1, λ) evolution under its threshold."""

    model_config = ConfigDict(extra="forbid")

    dataset: str = Field(description="Name of a dataset from GET /datasets", min_length=1, max_length=64)
    flops_multipliers: list[float] = Field(
        default_factory=lambda: list(PAPER_MULTIPLIERS),
        min_length=1,
        max_length=MAX_MULTIPLIERS,
        description=f"Multipliers of base_flops, one run each, each in [{MIN_MULTIPLIER}, {MAX_MULTIPLIER}], "
        "no duplicates (default: the paper's seven)",
    )
    generations: int = Field(ge=1, le=MAX_GENERATIONS, strict=True, description="Generations per run")
    children: int = Field(ge=1, le=MAX_CHILDREN, strict=True, description="Children (λ) per generation")
    epochs: int = Field(ge=1, le=MAX_EPOCHS, strict=True, description="Training epochs per child (upper bound)")
    seed: int = Field(default=0, ge=0, le=MAX_SEED, strict=True, description="Seed of mutation and training")
    base_flops: int = Field(
        default=BASE_FLOPS, ge=1, le=MAX_BASE_FLOPS, strict=True,
        description=f"{FLOPS_TEXT} of multiplier 1 (default: about 1 s on the STM32F746G-DISCO)",
    )
    device: str = Field(default=DEFAULT_DEVICE, description="Device profile of the Flops → latency model")
    search_space: dict[str, Any] | None = Field(
        default=None,
        description='Overrides of the default search space, e.g. {"input_size": {"low": 40, "high": 48}}'
    )
    batch_size: int = Field(
        default=DEFAULT_BATCH_SIZE, ge=2, le=1024, strict=True,
        description="Images per batch (at least 2: batch normalisation needs two values per channel)",
    )
    lr: float = Field(default=DEFAULT_LR, gt=0, le=10, description="Adam learning rate")
    patience: int = Field(
        default=DEFAULT_PATIENCE, ge=1, le=MAX_EPOCHS, strict=True,
        description="Epochs without validation improvement before training stops early",
    )
    penalty: Penalty = Field(
        default=DEFAULT_PENALTY,
        description="What selection minimises: accuracy = 1 − mean per-class validation accuracy, or val_loss",
    )
    final_epochs: int = Field(
        default=DEFAULT_FINAL_EPOCHS, ge=1, le=MAX_FINAL_EPOCHS, strict=True,
        description="Upper bound on the epochs of each run's final training of its best network "
        "(early stopping on validation loss; the paper uses 100)",
    )

    @field_validator("flops_multipliers")
    @classmethod
    def _distinct_multipliers(cls, values: list[float]) -> list[float]:
        for i, value in enumerate(values):
            if not math.isfinite(value) or not MIN_MULTIPLIER <= value <= MAX_MULTIPLIER:
                raise ValueError(f"item {i}: {value!r} is not in [{MIN_MULTIPLIER}, {MAX_MULTIPLIER}]")
        duplicates = sorted({v for v in values if values.count(v) > 1})
        if duplicates:
            raise ValueError(f"duplicate multipliers: {duplicates}")
        return values

    @field_validator("device")
    @classmethod
    def _known_device(cls, value: str) -> str:
        if value not in DEVICES:
            raise ValueError(f"unknown device {value!r}; known: {', '.join(sorted(DEVICES))}")
        return value

    @field_validator("search_space")
    @classmethod
    def _valid_space(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        try:
            SearchSpace.from_overrides(value)
        except (TypeError, KeyError) as exc:
            raise ValueError(f"search_space: {exc}") from None
        return value

    def resolved_space(self) -> SearchSpace:
        return SearchSpace.from_overrides(self.search_space)

    def recipe(self) -> dict[str, Any]:
        """The full training recipe the workers read (docs/DESIGN.md)."""
        return {
            "epochs": self.epochs, "batch_size": self.batch_size, "lr": self.lr, "patience": self.patience,
            "penalty": self.penalty, "seed": self.seed, "val_fraction": VAL_FRACTION,
            "final_epochs": self.final_epochs,
        }


# -- responses ----------------------------------------------------------------------------
class Page(_Out, Generic[T]):
    items: list[T] = Field(description="This page's items")
    total: int = Field(description="Items matching the query, over all pages")
    limit: int = Field(description="Page size asked for")
    offset: int = Field(description="Items skipped before this page")


class ValAccuracy(_Out):
    background: float = Field(description="Pixel accuracy of class background on the validation split, 0..1")
    grasp: float = Field(description="Pixel accuracy of class grasp on the validation split, 0..1")
    dont_grasp: float = Field(description="Pixel accuracy of class dont_grasp on the validation split, 0..1")
    mean: float = Field(description="Mean of the three per-class accuracies, 0..1")


class Progress(_Out):
    epoch: int = Field(description="Epochs completed so far")
    loss: float | None = Field(description="Training loss of the last epoch (cross-entropy)")


class CandidateOut(_Out):
    id: int = Field(description="Candidate id")
    run: int = Field(description="Id of the run (multiplier) the candidate belongs to")
    generation: int = Field(description="Generation index, 1-based")
    slot: int | None = Field(description="Child slot 0..children-1 in its generation; null for rejected children")
    genome: dict[str, Any] = Field(description="The genome (CONTRACT §1)")
    canonical: str = Field(description="Canonical string form of the genome")
    hash: str = Field(description="16-hex-digit hash of the canonical form")
    status: CandidateStatus = Field(description="queued, running, succeeded, failed, rejected (over the Flops "
                                    "threshold, never trained) or cached (result reused from an identical genome)")
    mutation: str | None = Field(description="What the mutation R_m changed in the parent")
    flops: int = Field(description=FLOPS_TEXT)
    params: int = Field(description="Trainable parameters (count)")
    predicted_latency_s: float = Field(description="Predicted inference latency on the search's device, seconds")
    flash_bytes: int = Field(description="Float32 weights, bytes")
    peak_ram_bytes: int = Field(description="Peak float32 activation memory during inference, bytes")
    fits_device: bool = Field(description="Whether weights fit in flash and peak activations in SRAM")
    rejection_reason: str | None = Field(description="Why a rejected child was never trained")
    val_accuracy: ValAccuracy | None = Field(description="Per-class pixel accuracy on the validation split")
    val_miou: float | None = Field(description="Mean intersection over union on the validation split, 0..1")
    val_loss: float | None = Field(description="Validation cross-entropy loss")
    penalty: float | None = Field(description="The selection penalty (lower is better)")
    epochs_run: int | None = Field(description="Epochs actually trained (early stopping)")
    train_seconds: float | None = Field(description="Wall-clock training time, seconds")
    worker: str | None = Field(description="Name of the worker that trained it")
    progress: Progress | None = Field(description="Training progress while running")
    cached_from: int | None = Field(description="Id of the candidate whose result a cached child reuses")
    error: str | None = Field(description="Why training failed")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")
    heartbeat_at: datetime | None = Field(description="UTC, last sign of life of the training job")


class Artifacts(_Out):
    onnx: str = Field(description="URL of the ONNX network")
    overlay: str = Field(description="URL of the PNG of predicted affordances over test images")
    metrics: str = Field(description="URL of the test metrics JSON")
    weights: str = Field(description="URL of the PyTorch state dict")


class FinalOut(_Out):
    """Final training of the run's best network; metrics and artifacts only once succeeded."""

    status: SearchStatus = Field(description="queued, running, succeeded, failed or cancelled")
    candidate: int = Field(description="Id of the candidate trained in full")
    metrics: dict[str, Any] | None = Field(description="Test metrics (per-class accuracy, F^w_β, grasp descriptors)")
    artifacts: Artifacts | None = Field(description="Links to the files, once succeeded")
    progress: Progress | None = Field(description="Training progress while running")
    error: str | None = Field(description="Why the final training failed")
    finished_at: datetime | None = Field(description="UTC")


class RunOut(_Out):
    id: int = Field(description="Run id")
    multiplier: float = Field(description="Multiplier of the search's base_flops")
    flops_threshold: int = Field(description=f"Children above this many {FLOPS_TEXT} are rejected")
    predicted_latency_budget_s: float = Field(description="Predicted latency of a network at the threshold, seconds")
    status: SearchStatus = Field(description="queued, running, succeeded, failed or cancelled")
    generation: int = Field(description="Generations completed")
    best: CandidateOut | None = Field(description="The succeeded or cached candidate with the lowest penalty")
    candidate_counts: dict[str, int] = Field(description="Candidates per status")
    final: FinalOut | None = Field(description="Final training of the best network (null before it is queued)")
    error: str | None = Field(description="Why the run failed")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")


class Recipe(_Out):
    epochs: int = Field(description="Training epochs per child (upper bound)")
    batch_size: int = Field(description="Images per batch")
    lr: float = Field(description="Adam learning rate")
    patience: int = Field(description="Early-stopping patience, epochs")
    penalty: Penalty = Field(description="What selection minimises: accuracy or val_loss")
    seed: int = Field(description="Seed of mutation and training")
    val_fraction: float = Field(description="Share of training images held out for validation")
    final_epochs: int = Field(default=DEFAULT_FINAL_EPOCHS, description="Upper bound on final-training epochs")


class SearchSummary(_Out):
    id: int = Field(description="Search id")
    status: SearchStatus = Field(description="queued, running, succeeded, failed or cancelled")
    status_reason: str | None = Field(description="Why the search ended as it did")
    dataset: str = Field(description="Dataset name")
    device: str = Field(description="Device profile name")
    flops_multipliers: list[float] = Field(description="Multipliers of base_flops, one run each")
    base_flops: int = Field(description=f"{FLOPS_TEXT} of multiplier 1")
    generations: int = Field(description="Generations per run")
    children: int = Field(description="Children (λ) per generation")
    epochs: int = Field(description="Training epochs per child (upper bound)")
    seed: int = Field(description="Seed of mutation and training")
    batch_size: int = Field(description="Images per batch")
    lr: float = Field(description="Adam learning rate")
    patience: int = Field(description="Early-stopping patience, epochs")
    penalty: Penalty = Field(description="What selection minimises: accuracy or val_loss")
    recipe: Recipe = Field(description="The full training recipe the workers use")
    search_space: dict[str, Any] = Field(description="The resolved search space")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")


class SearchOut(SearchSummary):
    runs: list[RunOut] = Field(description="One per multiplier, in the order submitted")


class DatasetOut(_Out):
    name: str = Field(description="Name a search request gives as dataset")
    kind: str = Field(description="synthetic, umd, iit_aff or folder")
    path: str | None = Field(description="Root directory of the files (null for synthetic)")
    options: dict[str, Any] = Field(description="Loader options of the manifest")


class HealthOut(_Out):
    status: Literal["ok", "degraded"] = Field(description="ok when the database and the queue both answer")
    database: str = Field(description="ok, or the error reaching it")
    queue: str = Field(description="ok, or the error reaching it")


class ErrorOut(_Out):
    detail: str = Field(description="What is wrong")
