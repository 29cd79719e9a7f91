"""Learning-curve pruning of full-fidelity children (a search's ``prune``): when a child may stop early.

After each epoch a training child's validation accuracy curve so far is judged against its
generation's *best* (the highest mean validation accuracy among its siblings already fully
trained) and against the *reference curves* of its search (the per-epoch mean validation
accuracy of children it fully trained, on the same dataset and recipe). At epoch ``e``:

- never before :func:`min_epochs` (at least :data:`MIN_EPOCHS`, or every epoch but the last
  in a shorter recipe, and :data:`MIN_SHARE` of the recipe's epochs), never at the recipe's
  last epoch (nothing left to save), never while the
  generation has no fully trained child (no best) or no reference curve reaches epoch ``e``;
- the *gain allowed* is the largest gain any reference curve made from its epoch ``e`` to its
  end (its highest accuracy at epoch ``e`` or later, minus its accuracy at ``e``);
- the child is pruned when its best accuracy so far + the gain allowed + :data:`SLACK` is
  still below the best: even the most a fully trained curve of its search gained from that
  point on would not take it there.

The rule is optimistic for the child (its best epoch so far, the largest gain of any
reference, a slack on top), so it stops only children that are clearly behind. Pure:
the planner gives it what it read from the store and records the reason it returns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

MIN_EPOCHS = 2
"""No child is pruned before it trained this many epochs, or all but its last in a recipe of fewer than three (a
2-epoch child may stop after its first: with two epochs at least, such a recipe could never prune)."""
MIN_SHARE = 0.25
"""Nor before it trained this share of the recipe's epochs (rounded up)."""
SLACK = 0.02
"""Mean accuracy (0..1) granted on top of the gain allowed: the noise of one validation score."""

Curve = Sequence[float | None]
"""Mean validation accuracy after each epoch, epoch 1 first (``None`` where it was undefined)."""


def min_epochs(epochs: int) -> int:
    """The epochs a child trains before it may be pruned, of a recipe of ``epochs`` (at least one)."""
    return max(min(MIN_EPOCHS, epochs - 1), math.ceil(MIN_SHARE * epochs), 1)


def gain_from(curve: Curve, epoch: int) -> float | None:
    """How much ``curve`` gained from ``epoch`` (1-based) to its end: its highest accuracy at ``epoch`` or later
    minus its accuracy at ``epoch``; ``None`` when it did not reach ``epoch`` or has no accuracy there."""
    if len(curve) < epoch:
        return None
    at = curve[epoch - 1]
    if at is None:
        return None
    return max(a for a in curve[epoch - 1:] if a is not None) - at


def prune_reason(curve: Curve, epochs: int, best: float | None, references: Sequence[Curve],
                 slack: float = SLACK) -> str | None:
    """Why a child whose accuracy curve so far is ``curve`` should stop now, or ``None`` to let it go on.

    ``epochs``: the recipe's; ``best``: its generation's best mean validation accuracy among fully
    trained siblings (``None``: none yet); ``references``: the accuracy curves of fully trained children
    of its search. The reason names its accuracy at this epoch, the gain allowed and the best it cannot
    reach (see the module's rule).
    """
    epoch = len(curve)
    if best is None or epoch < min_epochs(epochs) or epoch >= epochs:
        return None
    reached = [float(a) for a in curve if a is not None]
    gains = [g for g in (gain_from(reference, epoch) for reference in references) if g is not None]
    if not reached or not gains:
        return None
    accuracy, allowed = max(reached), max(gains)
    if accuracy + allowed + slack >= best:
        return None
    return (f"pruned after epoch {epoch} of {epochs}: its best mean validation accuracy so far, {accuracy:.3f}, "
            f"plus the largest gain any of {len(gains)} fully trained curves of its search made from epoch {epoch} "
            f"to its end, {allowed:.3f}, and a slack of {slack:.3f}, stays below its generation's best, {best:.3f}")
