"""Deterministic split assignment by group.

Groups (an object instance for UMD, an image for IIT-AFF, the folder layout and
``synthetic``) are ranked by the SHA-256 of ``"<salt>:<seed>:<group>"``; the first
``round(fraction x groups)`` (at least one) are held out. The ranking depends only on the
group names and the seed, never on listing order, so it is stable across hosts.

- The **test** split is a property of the dataset: salt ``test``, seed and fraction from
  the dataset options ``test_seed`` (default 0) and ``test_fraction`` (default 0.2). It is
  the same for every search on that dataset and is never used for selection.
- The **validation** split is held out of the remaining training groups with the recipe's
  ``seed`` and ``val_fraction`` (salt ``val``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from core.datasets.splits import DEFAULT_TEST_FRACTION, held_out_groups
from worker.datasets.base import DatasetError

__all__ = ["DEFAULT_TEST_FRACTION", "check_fraction", "held_out_groups", "train_val_indices"]


def check_fraction(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
        raise DatasetError(f"{name}: expected a fraction strictly between 0 and 1 (got {value!r})")
    return float(value)


def train_val_indices(
    groups: np.ndarray, group_names: Sequence[str], seed: int, val_fraction: float, where: str
) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into ``groups``) of the training and validation crops."""
    present = sorted({group_names[g] for g in np.unique(groups)})
    if len(present) < 2:
        raise DatasetError(
            f"{where}: the training split has {len(present)} group(s); at least 2 are needed to hold out a "
            "validation split (expected more images or object instances)"
        )
    val = held_out_groups(present, val_fraction, seed, "val")
    is_val = np.array([group_names[g] in val for g in range(len(group_names))], dtype=bool)[groups]
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)
