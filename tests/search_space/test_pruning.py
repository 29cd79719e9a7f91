"""Learning-curve pruning's rule (pure): when a full-fidelity child may stop early."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from search_space.pruning import MIN_EPOCHS, SLACK, gain_from, min_epochs, prune_reason

# A fully trained curve of 8 epochs that gained 0.10 from epoch 2 (0.40) to its highest (0.50).
REFERENCE = [0.30, 0.40, 0.45, 0.47, 0.50, 0.49, 0.50, 0.50]
HOPELESS = [0.10, 0.20]  # 0.20 + 0.10 + 0.02 = 0.32 < 0.60


def test_a_hopeless_curve_is_pruned_with_a_reason_naming_every_figure() -> None:
    reason = prune_reason(HOPELESS, 8, best=0.60, references=[REFERENCE])
    assert reason is not None
    assert "after epoch 2 of 8" in reason and "0.200" in reason  # its accuracy at the epoch
    assert "0.100" in reason and f"{SLACK:.3f}" in reason  # the gain allowed, and the slack
    assert "best, 0.600" in reason  # the best it cannot reach


def test_no_best_yet_never_prunes() -> None:
    assert prune_reason(HOPELESS, 8, best=None, references=[REFERENCE]) is None


def test_no_reference_curve_reaching_the_epoch_never_prunes() -> None:
    assert prune_reason(HOPELESS, 8, best=0.60, references=[]) is None
    assert prune_reason(HOPELESS, 8, best=0.60, references=[[0.3]]) is None  # it early-stopped at epoch 1


@pytest.mark.parametrize(("epochs", "minimum"), [(3, 2), (4, 2), (8, 2), (9, 3), (20, 5), (100, 25)])
def test_the_minimum_epochs_are_two_and_a_quarter_of_the_recipe(epochs: int, minimum: int) -> None:
    assert min_epochs(epochs) == minimum >= MIN_EPOCHS


@pytest.mark.parametrize(("epochs", "minimum"), [(1, 1), (2, 1)])
def test_a_recipe_shorter_than_three_epochs_may_prune_after_its_first(epochs: int, minimum: int) -> None:
    assert min_epochs(epochs) == minimum


def test_a_two_epoch_child_is_pruned_after_its_first_epoch_and_never_at_its_last() -> None:
    two = [0.30, 0.45]  # gained 0.15 from epoch 1
    assert prune_reason([0.10], 2, best=0.60, references=[two]) is not None  # 0.10 + 0.15 + 0.02 < 0.60
    assert prune_reason([0.50], 2, best=0.60, references=[two]) is None
    assert prune_reason([0.10, 0.10], 2, best=0.60, references=[two]) is None  # its last epoch


def test_nothing_is_pruned_before_the_minimum_epochs_or_at_the_last_epoch() -> None:
    assert prune_reason([0.1], 8, best=0.9, references=[REFERENCE]) is None  # one epoch: too early
    assert prune_reason([0.1, 0.1], 20, best=0.9, references=[REFERENCE * 3]) is None  # 2 < 5 of 20
    assert prune_reason([0.1] * 5, 20, best=0.9, references=[REFERENCE * 3]) is not None
    assert prune_reason([0.1] * 8, 8, best=0.9, references=[REFERENCE]) is None  # its training is over anyway


def test_a_curve_that_may_still_reach_the_best_goes_on() -> None:
    # 0.50 + 0.10 + 0.02 = 0.62 >= 0.60: the reference's gain could take it there
    assert prune_reason([0.45, 0.50], 8, best=0.60, references=[REFERENCE]) is None
    # the slack alone keeps a child just short of the best
    assert prune_reason([0.45, 0.50], 8, best=0.61, references=[[0.3, 0.5, 0.59]]) is None


def test_the_largest_gain_of_any_reference_is_allowed() -> None:
    steep = [0.05, 0.10, 0.20, 0.60]  # gained 0.50 from epoch 2
    assert prune_reason(HOPELESS, 8, best=0.60, references=[REFERENCE]) is not None
    assert prune_reason(HOPELESS, 8, best=0.60, references=[REFERENCE, steep]) is None


def test_the_childs_best_epoch_so_far_counts_not_its_last() -> None:
    # a dip at epoch 3: its best (0.50) + 0.05 + 0.02 reaches 0.56 (best 0.55); its last (0.30) would not
    flat = [0.4, 0.4, 0.4, 0.45, 0.45]
    assert prune_reason([0.2, 0.5, 0.3], 8, best=0.55, references=[flat]) is None
    assert prune_reason([0.2, 0.3, 0.3], 8, best=0.55, references=[flat]) is not None


def test_undefined_accuracies_are_skipped() -> None:
    assert gain_from([0.3, None, 0.5], 2) is None
    assert gain_from([0.3, 0.4, None, 0.6], 2) == pytest.approx(0.2)
    assert prune_reason([None, None], 8, best=0.6, references=[REFERENCE]) is None
    assert prune_reason([None, 0.2], 8, best=0.6, references=[REFERENCE]) is not None


curves = st.lists(st.floats(0, 1), min_size=1, max_size=12)


@given(curves, st.integers(1, 12), st.floats(0, 1), st.lists(curves, max_size=4))
def test_a_child_is_never_pruned_when_its_accuracy_plus_the_slack_reaches_the_best(
    curve: list[float], epochs: int, best: float, references: list[list[float]]
) -> None:
    if max(curve) + SLACK >= best:  # every gain is >= 0: no reference can make it hopeless
        assert prune_reason(curve, epochs, best, references) is None
