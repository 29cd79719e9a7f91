"""Split assignment by group, shared by the worker's loaders and the catalog's counts (pure: hashlib only).

Groups (an object instance for UMD, an image for IIT-AFF, the folder layout and
``synthetic``) are ranked by the SHA-256 of ``"<salt>:<seed>:<group>"``; the first
``round(fraction x groups)`` (at least one, never all) are held out: the test split with
salt ``test`` and the dataset's ``test_fraction``/``test_seed``, the validation split out
of the remaining training groups with salt ``val`` and a recipe's ``val_fraction``/``seed``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence

DEFAULT_TEST_FRACTION = 0.2


def held_out_groups(groups: Sequence[str], fraction: float, seed: int, salt: str) -> set[str]:
    """The groups held out at ``fraction`` (at least one, never all), ranked by SHA-256 of ``salt:seed:group``."""
    unique = sorted(set(groups))
    ranked = sorted(unique, key=lambda g: hashlib.sha256(f"{salt}:{seed}:{g}".encode()).digest())
    n = min(max(1, round(fraction * len(unique))), len(unique) - 1)
    return set(ranked[:n])


def split_counts(
    objects: Mapping[str, int], test_fraction: float, test_seed: int, val_fraction: float, seed: int
) -> dict[str, int]:
    """Object crops per split, from the crops of each group, as the worker splits them.

    Test holds out groups of every source (``test_fraction``, ``test_seed``); validation
    holds out groups of the training crops (``val_fraction``, ``seed``: a recipe's).
    """
    test = held_out_groups(list(objects), test_fraction, test_seed, "test") if len(objects) >= 2 else set()
    training = [g for g, n in objects.items() if g not in test and n > 0]
    val = held_out_groups(training, val_fraction, seed, "val") if len(training) >= 2 else set()
    return {"train": sum(objects[g] for g in training if g not in val), "val": sum(objects[g] for g in val),
            "test": sum(objects[g] for g in test)}
