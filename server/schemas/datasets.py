"""Bodies of ``/datasets``: a dataset, its counts per split and its class balance."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from server.schemas.common import Out


class DatasetCounts(Out):
    images: int = Field(description="Source images (files), every split together")
    train: int = Field(description="Object crops (images) in the training split, with the default recipe's "
                                   "validation hold-out (seed 0, val_fraction 0.15; a search's seed moves a few)")
    val: int = Field(description="Object crops (images) in the validation split, with the default recipe's hold-out")
    test: int = Field(description="Object crops (images) in the test split (fixed by the dataset)")


class ClassBalance(Out):
    background: float = Field(description="Fraction (0 to 1) of all mask pixels that are background")
    grasp: float = Field(description="Fraction (0 to 1) of all mask pixels that are grasp")
    dont_grasp: float = Field(description="Fraction (0 to 1) of all mask pixels that are dont_grasp")


class DatasetOut(Out):
    name: str = Field(description="Name a search request gives as dataset")
    kind: str = Field(description="synthetic, umd, iit_aff or folder")
    path: str | None = Field(description="Root directory of the files (null for synthetic)")
    options: dict[str, Any] = Field(description="Loader options of the manifest")
    private: bool = Field(description="True for a dataset your team uploaded: no other team lists or uses it")
    counts: DatasetCounts | None = Field(
        description="Images and object crops per split (null: never measured, e.g. a dataset "
                                  "registered without --check)")
    class_balance: ClassBalance | None = Field(
        description="Fractions of mask pixels per class, over every mask at full resolution "
                                  "(null: not measured; the synthetic generator's is not)")
