"""The cost benchmark's peer baseline: Optuna's TPE sampler driving the same child training over the same space.

:func:`suggest_genome` encodes :mod:`search_space.genome`'s variable-length genome for Optuna's define-by-run
interface, every value drawn from the run's :class:`~search_space.space.SearchSpace`: the input size (an index
into the space's sizes, so an even-only space stays even), the head's filters, the number of blocks and, for each
block that number makes exist (conditional parameters ``block<i>.<field>``, which TPE's ``group`` option models
apart), its expansion, kernel, stride, activation and filters. A genome needs two stride-2 blocks: when the drawn
strides have fewer, the first stride-1 blocks become stride 2 (:func:`repaired_strides`), so every draw is a genome
of the space, and the same draw always the same genome.

:func:`tpe_run` asks TPE for one proposal at a time and judges it by the run's
:class:`~search_space.constraints.Limits`, as the planner judges a child: a proposal that breaks a constraint is not
trained, not counted as a trained network, and is told to TPE as infeasible
(:meth:`optuna.trial.Trial.set_constraint` of the constraint it breaks: its excess over the limit, relative; TPE
ranks infeasible trials below every feasible one). A proposal equal to one already trained is told that result, as
the planner's dedup would, at no cost. Every other proposal is trained by ``train`` (in the benchmark: the worker's
:func:`worker.training.evaluate`, the code ``affnas evaluate`` runs, with the default search's recipe) and told its
penalty, until as many networks are trained as the affnas search trains per run, or ``max_proposals`` are asked.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from benchmarks.cost_measures import CACHED, REJECTED, TRAINED, Step
from search_space.constraints import Limits
from search_space.genome import MIN_STRIDE2_BLOCKS, Block, Genome
from search_space.space import SearchSpace

WORST_PENALTY = 1.0
"""What an infeasible trial is told (its value is not used: TPE orders infeasible trials by their violation)."""


@dataclass(frozen=True, slots=True)
class Trained:
    """What training one proposal gave: its penalty (what TPE minimises), validation mean and images × epochs."""

    penalty: float
    val_mean: float
    images: int


def repaired_strides(strides: list[int]) -> list[int]:
    """``strides`` with the first stride-1 blocks made stride 2 until there are :data:`MIN_STRIDE2_BLOCKS`."""
    out = list(strides)
    missing = MIN_STRIDE2_BLOCKS - sum(s == 2 for s in out)
    for i, s in enumerate(out):
        if missing <= 0:
            break
        if s != 2:
            out[i], missing = 2, missing - 1
    return out


def suggest_genome(trial: Any, space: SearchSpace) -> Genome:
    """A genome of ``space`` from ``trial``'s suggestions (the module's docstring)."""
    sizes = space.input_sizes()
    input_size = sizes[trial.suggest_int("input_size_index", 0, len(sizes) - 1)]
    head_filters = trial.suggest_int("head_filters", space.head_filters.low, space.head_filters.high)
    n = trial.suggest_int("num_blocks", max(space.num_blocks.low, MIN_STRIDE2_BLOCKS), space.num_blocks.high)
    drawn = []
    for i in range(n):
        drawn.append({
            "expand_filters": trial.suggest_int(f"block{i}.expand_filters", space.expand_filters.low,
                                                space.expand_filters.high),
            "kernel_size": trial.suggest_int(f"block{i}.kernel_size", space.kernel_size.low, space.kernel_size.high),
            "stride": trial.suggest_categorical(f"block{i}.stride", list(space.strides)),
            "activation": trial.suggest_categorical(f"block{i}.activation", list(space.activations)),
            "filters": trial.suggest_int(f"block{i}.filters", space.filters.low, space.filters.high),
        })
    strides = repaired_strides([int(b["stride"]) for b in drawn])
    blocks = tuple(Block(expand_filters=b["expand_filters"], kernel_size=b["kernel_size"], stride=s,  # type: ignore[arg-type]
                         activation=b["activation"], filters=b["filters"]) for b, s in zip(drawn, strides, strict=True))
    return Genome(input_size=input_size, head_filters=head_filters, blocks=blocks)


def new_study(seed: int, n_startup_trials: int = 10) -> Any:
    """A minimising study with TPE (seeded, multivariate, grouped for the conditional blocks; it reads the trials'
    constraints)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with warnings.catch_warnings():  # multivariate and group are marked experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True, group=True,
                                             n_startup_trials=n_startup_trials)
    return optuna.create_study(direction="minimize", sampler=sampler)


def tpe_run(study: Any, space: SearchSpace, limits: Limits, train: Callable[[Genome], Trained], n_trained: int,
            max_proposals: int) -> tuple[list[Step], dict[str, int]]:
    """Propose, judge and train until ``n_trained`` networks are trained (the module's docstring): the run's steps in
    the order asked and its counts (``proposals``, ``infeasible``, ``repeated``, ``trained``)."""
    import optuna

    results: dict[str, Trained] = {}
    steps: list[Step] = []
    counts = {"proposals": 0, "infeasible": 0, "repeated": 0, "trained": 0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        while counts["trained"] < n_trained and counts["proposals"] < max_proposals:
            trial = study.ask()
            counts["proposals"] += 1
            genome = suggest_genome(trial, space)
            canonical = genome.canonical()
            broken = limits.violation(genome)
            if broken is not None:
                trial.set_constraint(broken.constraint, broken.value / broken.limit - 1.0)  # > 0: over its limit
                study.tell(trial, WORST_PENALTY)
                counts["infeasible"] += 1
                steps.append(Step(canonical, REJECTED))
                continue
            if canonical in results:
                known = results[canonical]
                study.tell(trial, known.penalty)
                counts["repeated"] += 1
                steps.append(Step(canonical, CACHED, images=known.images, source="run"))
                continue
            result = results[canonical] = train(genome)
            study.tell(trial, result.penalty)
            counts["trained"] += 1
            steps.append(Step(canonical, TRAINED, images=result.images, penalty=result.penalty,
                              val_mean=result.val_mean))
    return steps, counts
