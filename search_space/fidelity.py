"""How long children train: full fidelity, or successive halving over the recipe's epochs.

Under ``full`` every child trains for the recipe's epochs. Under ``halving`` a generation
trains in rungs: every child for the first rung's epochs, then only the best ``1/eta`` of
them go on, from their checkpoint, to the next rung's epochs, and so on up to the
recipe's epochs (Jamieson & Talwalkar's successive halving, one bracket per generation).
Only a fully trained child can become the parent or the run's best.

Each is a :class:`FidelityKind` registered in :data:`FIDELITIES` (:mod:`search_space.registry`; the first,
``full``, is the default): its name, description, parameters (``halving``: ``eta``) and rungs.

Pure and torch-free: the planner records what :func:`promoted` decides.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from search_space.registry import Parameter, Registry

Fidelity = str
"""The name of a fidelity registered in :data:`FIDELITIES`."""

DEFAULT_ETA = 3
"""Halving keeps the best third of a rung (the value Hyperband's authors recommend)."""
MIN_ETA, MAX_ETA = 2, 8


def rung_epochs(epochs: int, children: int, eta: int) -> tuple[int, ...]:
    """The epochs each rung trains a child up to, the last being the recipe's ``epochs``.

    A rung is added below the first while it keeps at least one epoch (``first // eta``)
    and the rung above would still start with more than one child: ``epochs=8, children=4,
    eta=3`` gives ``(2, 8)``; ``epochs=10, children=8, eta=2`` gives ``(1, 2, 5, 10)``.
    One rung (``(epochs,)``) is full fidelity.
    """
    if eta < MIN_ETA:
        raise ValueError(f"eta: at least {MIN_ETA}, got {eta}")
    rungs = [epochs]
    survivors = children
    while survivors > 1 and rungs[0] // eta >= 1:
        rungs.insert(0, rungs[0] // eta)
        survivors = max(1, survivors // eta)
    return tuple(rungs)


def survivors(started: int, eta: int) -> int:
    """How many of the ``started`` children of a rung go on to the next: ``started // eta``, at least one."""
    return max(1, started // eta)


@dataclass(frozen=True, slots=True)
class RungResult:
    """A child that finished a rung below the last: its id, its penalty and its slot (ties: the lower slot)."""

    id: int
    penalty: float
    slot: int


def promoted(results: Sequence[RungResult], started: int, eta: int) -> list[int]:
    """The ids of the children that go on to the next rung: the best :func:`survivors` by penalty.

    ``started`` counts the children that began the rung (failed ones included), so a failure
    does not raise the share that goes on.
    """
    ranked = sorted(results, key=lambda r: (r.penalty, r.slot, r.id))
    return [r.id for r in ranked[: survivors(started, eta)]]


def fully_trained(epochs_run: int, epochs_target: int, recipe_epochs: int) -> bool:
    """Whether a result trained to ``epochs_target`` stands for the whole recipe.

    True at the last rung, and below it when early stopping ended training before the
    rung's target (more epochs would not have been trained under full fidelity either).
    """
    return epochs_target >= recipe_epochs or epochs_run < epochs_target


@dataclass(frozen=True, slots=True)
class FidelityKind:
    """A way children train: its name, what the API says of it, its parameters and its rungs."""

    name: str
    description: str
    parameters: tuple[Parameter, ...]
    in_rungs: bool
    """Whether children train in rungs (their rung, epochs target and checkpoints are recorded)."""
    rungs: Callable[[int, int, Mapping[str, int]], tuple[int, ...]]
    """The epochs each rung trains up to, of the recipe's epochs, the children and the parameters."""


FIDELITIES: Registry[FidelityKind] = Registry("fidelity")
FULL = FIDELITIES.register(FidelityKind(
    "full", "every child the recipe's epochs", (), False, lambda epochs, children, params: (epochs,))).name
HALVING = FIDELITIES.register(FidelityKind(
    "halving", "successive halving within each generation: every child trains a first rung of epochs, only the "
    "best 1/eta go on from their checkpoint, up to the recipe's epochs; only fully trained children may be the "
    "parent or the best",
    (Parameter("eta", f"halving only: the share 1/eta of a rung's children that go on (default {DEFAULT_ETA})",
               MIN_ETA, MAX_ETA, lambda children, params: DEFAULT_ETA),),
    True, lambda epochs, children, params: rung_epochs(epochs, children, params["eta"]))).name
