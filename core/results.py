"""What training produces: a child's :class:`EvaluationResult`, a run's :class:`FinalTrainingResult`.

The worker builds them, the planner records them (``core.db.models.result_columns``), and
the API reports the child's figures with the same field types and descriptions.
Undefined scores (a class absent from the validation split) are ``None``, never ``nan``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from core.artifacts import ARTIFACT_FILES, REQUIRED_ARTIFACTS


def _nan_is_none(value: Any) -> Any:
    return None if isinstance(value, float) and math.isnan(value) else value


Score = Annotated[float | None, BeforeValidator(_nan_is_none)]
"""A score in 0..1 that is ``None`` where it is undefined (``nan`` is taken as undefined)."""
Loss = Annotated[float | None, BeforeValidator(_nan_is_none)]
"""A cross-entropy loss, ``None`` where it was not finite (a diverging epoch)."""


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True)


class ValAccuracy(_Frozen):
    """Per-class pixel accuracy on the validation split (the paper's Table I)."""

    background: Score = Field(description="Pixel accuracy of class background on the validation split, 0..1")
    grasp: Score = Field(description="Pixel accuracy of class grasp on the validation split, 0..1")
    dont_grasp: Score = Field(description="Pixel accuracy of class dont_grasp on the validation split, 0..1")
    mean: Score = Field(description="Mean of the per-class accuracies that are defined, 0..1")

    def complete(self) -> bool:
        """Whether every class was present in the validation split (every score is defined)."""
        return None not in (self.background, self.grasp, self.dont_grasp, self.mean)



class EpochRecord(_Frozen):
    """One epoch of a training run: the learning curve's point."""

    epoch: int = Field(description="Epoch, 1-based")
    train_loss: Loss = Field(description="Mean cross-entropy of the epoch's training batches")
    val_loss: Loss = Field(description="Cross-entropy on the validation split after the epoch")
    val_accuracy_mean: Score = Field(description="Mean per-class pixel accuracy on the validation split, 0..1")


class EvaluationResult(_Frozen):
    """A trained child, scored at its best epoch (lowest validation loss)."""

    val_accuracy: ValAccuracy = Field(description="Per-class pixel accuracy on the validation split")
    val_miou: Score = Field(description="Mean intersection over union on the validation split, 0..1")
    val_loss: float = Field(description="Validation cross-entropy loss")
    penalty: float = Field(description="The selection penalty P_f (lower is better)")
    epochs_run: int = Field(description="Epochs actually trained (early stopping)")
    train_seconds: float = Field(description="Wall-clock training time, seconds")
    best_epoch: int = Field(default=0, description="The epoch whose scores these are")
    data_seconds: float = Field(default=0.0, description="Time to load (or, on a cold cache, decode) the splits, s")
    skipped: int = Field(default=0, description="Unreadable dataset files skipped")
    n_train: int = Field(default=0, description="Training crops")
    n_val: int = Field(default=0, description="Validation crops")
    history: list[EpochRecord] = Field(default_factory=list, description="Every epoch trained, in order")
    inherited: dict[str, Any] | None = Field(
        default=None, description="What the child took from its parent's trained weights (weight inheritance)")
    prune_reason: str | None = Field(
        default=None, description="Why training stopped early (learning-curve pruning): the result is then of the "
        "epochs it trained, scored at its best epoch so far; None: it was not pruned")
    proxies: dict[str, float | None] | None = Field(
        default=None, description="Zero-cost proxies of its untrained network, scored on one training batch before "
                                  "it trained (name → score; a null score: that proxy failed; null: not computed)")
    simulated: bool = Field(
        default=False, description="Whether a simulated trainer made it up (AFFNAS_TRAINER=simulated, for benchmarks "
                                   "of the orchestration only) instead of training the network")
    checkpoint: bytes | None = Field(
        default=None, exclude=True, repr=False,
        description="The training checkpoint after the last epoch, when the job was asked to keep it")


class FinalTrainingResult(_Frozen):
    """A run's best network trained in full: its test metrics and its artifacts' bytes (kept in SQL)."""

    metrics: dict[str, Any] = Field(description="Test metrics and how they were obtained (metrics.json)")
    artifacts: dict[str, bytes] = Field(
        description="Files of :data:`core.artifacts.ARTIFACT_FILES` by kind: the weights, the ONNX "
                    "network, the metrics JSON and the overlay PNG always; the fp32 and int8 TFLite files where "
                    "the worker could export them")

    @model_validator(mode="after")
    def _every_artifact(self) -> FinalTrainingResult:
        missing, unknown = REQUIRED_ARTIFACTS - set(self.artifacts), set(self.artifacts) - set(ARTIFACT_FILES)
        if missing or unknown:
            raise ValueError(f"artifacts: a final model has {sorted(REQUIRED_ARTIFACTS)} and may have "
                             f"{sorted(set(ARTIFACT_FILES) - REQUIRED_ARTIFACTS)} (missing {sorted(missing)}, "
                             f"unknown {sorted(unknown)})")
        return self

    def largest_artifact(self) -> tuple[str, int]:
        """The kind and size (bytes) of the largest artifact."""
        kind = max(self.artifacts, key=lambda k: len(self.artifacts[k]))
        return kind, len(self.artifacts[kind])


class BoardReading(_Frozen):
    """What a board command printed for one model: its one JSON line (``affnas board-agent``)."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    latency_s: float = Field(gt=0, allow_inf_nan=False, description="Measured inference latency on the board, s")
    ram_bytes: int = Field(ge=0, le=2**62, description="RAM the model used on the board (its arena), bytes")
    flash_bytes: int = Field(ge=0, le=2**62, description="Flash the model took on the board, bytes")


@dataclass(frozen=True, slots=True)
class Failure:
    """Training that ended without a result, and why (the text recorded as the row's ``error``)."""

    error: str


TrainingOutcome = EvaluationResult | Failure
FinalOutcome = FinalTrainingResult | Failure
