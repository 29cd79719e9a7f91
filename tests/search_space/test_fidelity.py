"""Successive halving's schedule and promotion (pure)."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from search_space.fidelity import RungResult, fully_trained, promoted, rung_epochs, survivors


@pytest.mark.parametrize(("epochs", "children", "eta", "rungs"), [
    (8, 4, 3, (2, 8)),
    (8, 4, 2, (2, 4, 8)),
    (10, 8, 2, (1, 2, 5, 10)),
    (10, 8, 3, (1, 3, 10)),
    (2, 4, 3, (2,)),  # no rung of at least one epoch below: full fidelity
    (8, 1, 3, (8,)),  # one child has nobody to race
    (1, 8, 2, (1,)),
])
def test_rung_epochs(epochs: int, children: int, eta: int, rungs: tuple[int, ...]) -> None:
    assert rung_epochs(epochs, children, eta) == rungs


@given(st.integers(1, 200), st.integers(1, 64), st.integers(2, 8))
def test_rungs_rise_to_the_recipes_epochs_and_each_keeps_a_child(epochs: int, children: int, eta: int) -> None:
    rungs = rung_epochs(epochs, children, eta)
    assert rungs[-1] == epochs and rungs[0] >= 1
    assert all(a < b for a, b in itertools.pairwise(rungs))
    alive = children
    for _ in rungs[1:]:
        assert alive > 1  # a rung is only added where more than one child races in the rung below
        alive = survivors(alive, eta)


def test_eta_below_two_is_refused() -> None:
    with pytest.raises(ValueError, match="eta: at least 2"):
        rung_epochs(8, 4, 1)


def test_promoted_are_the_best_share_of_those_that_started() -> None:
    results = [RungResult(id=10 + i, penalty=p, slot=i) for i, p in enumerate([0.5, 0.2, 0.9, 0.2, 0.4, 0.7])]
    assert promoted(results, started=6, eta=3) == [11, 13]  # ties go to the lower slot
    assert promoted(results, started=6, eta=2) == [11, 13, 14]
    # two of eight failed: still 8 // 3 go on, not 6 // 3
    assert promoted(results, started=8, eta=3) == [11, 13]
    assert promoted(results[:1], started=2, eta=3) == [10]  # at least one


def test_fully_trained() -> None:
    assert fully_trained(epochs_run=8, epochs_target=8, recipe_epochs=8)
    assert not fully_trained(epochs_run=2, epochs_target=2, recipe_epochs=8)
    assert fully_trained(epochs_run=3, epochs_target=4, recipe_epochs=8)  # early stopping ended it
