"""The training recipe: how a search's children (and each run's best network) are trained.

One torch-free type, with every default and bound in this module. The API's request
takes the recipe's fields (``epochs`` required there), the search stores it as JSON, the
planner keys the dedup cache on it, the worker trains with it, and the API reports it.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field

Penalty = Literal["accuracy", "val_loss"]
"""What selection minimises: ``accuracy`` (P_f = 1 − mean per-class validation accuracy) or ``val_loss``."""
PENALTIES: tuple[str, ...] = get_args(Penalty)

MAX_EPOCHS = 1000
MAX_FINAL_EPOCHS = 1000
MAX_BATCH_SIZE = 1024
MAX_LR = 10.0
MAX_SEED = 2**32 - 1

Epochs = Annotated[int, Field(ge=1, le=MAX_EPOCHS, strict=True, description="Training epochs per child (upper bound)")]
BatchSize = Annotated[int, Field(
    ge=2, le=MAX_BATCH_SIZE, strict=True,
    description="Images per batch (at least 2: batch normalisation needs two values per channel)",
)]
LearningRate = Annotated[float, Field(
    gt=0, le=MAX_LR, strict=True, allow_inf_nan=False, description="Adam learning rate",
)]
Patience = Annotated[int, Field(
    ge=1, le=MAX_EPOCHS, strict=True, description="Epochs without validation improvement before training stops early",
)]
PenaltyName = Annotated[Penalty, Field(
    description="What selection minimises: accuracy = 1 − mean per-class validation accuracy, or val_loss",
)]
Seed = Annotated[int, Field(ge=0, le=MAX_SEED, strict=True, description="Seed of mutation and training")]
ValFraction = Annotated[float, Field(
    gt=0, lt=1, strict=True, allow_inf_nan=False,
    description="Share of the training images held out for validation (the same for every search)",
)]
FinalEpochs = Annotated[int, Field(
    ge=1, le=MAX_FINAL_EPOCHS, strict=True,
    description="Upper bound on the epochs of each run's final training of its best network "
    "(early stopping on validation loss; the paper uses 100)",
)]


class Recipe(BaseModel):
    """How a child is trained (and, with ``final_epochs``, how each run's best network is)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    epochs: Epochs = 10
    batch_size: BatchSize = 64
    lr: LearningRate = 0.001
    patience: Patience = 3
    penalty: PenaltyName = "accuracy"
    seed: Seed = 0
    val_fraction: ValFraction = 0.15
    final_epochs: FinalEpochs = 100

    def child_training(self) -> dict[str, Any]:
        """The fields a child's training result depends on (all but ``final_epochs``), as JSON values.

        The dedup cache keys on them: two children with the same genome, dataset and these
        fields have the same result.
        """
        return self.model_dump(mode="json", exclude={"final_epochs"})


DEFAULT_RECIPE = Recipe()
"""Every default of the recipe; ``affnas evaluate`` trains with it unless told otherwise."""
