"""The state of a training run between epochs: its best epoch so far and its learning curve."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from core.results import EpochRecord


@dataclass
class FitState:
    """The best epoch so far of a training run (lowest validation loss)."""

    best_loss: float = math.inf
    best_epoch: int = 0
    best_confusion: np.ndarray | None = None
    best_weights: dict[str, torch.Tensor] | None = None
    epochs_run: int = 0
    train_loss: float = math.nan
    history: list[EpochRecord] = field(default_factory=list)
    """Every epoch's losses and validation accuracy (the learning curve)."""
    prune_reason: str | None = None
    """Why training stopped after its last epoch although more were due (learning-curve pruning)."""

    def best_confusion_matrix(self) -> np.ndarray:
        """The validation confusion matrix of the best epoch; raises when no epoch had a finite loss."""
        if self.best_confusion is None:
            raise RuntimeError(f"training diverged: the validation loss was not finite in any of "
                               f"{self.epochs_run} epochs (a smaller lr may help)")
        return self.best_confusion
