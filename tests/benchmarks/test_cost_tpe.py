"""The TPE baseline: its genome encoding draws genomes of the run's space, and a proposal that breaks the run's
constraints is told to TPE as infeasible, never trained or counted."""

from __future__ import annotations

import pytest

optuna = pytest.importorskip("optuna")

from benchmarks.cost_measures import CACHED, REJECTED, TRAINED  # noqa: E402
from benchmarks.cost_tpe import Trained, new_study, repaired_strides, suggest_genome, tpe_run  # noqa: E402
from search_space.constraints import Limits  # noqa: E402
from search_space.devices import STM32F746G_DISCO  # noqa: E402
from search_space.genome import Genome  # noqa: E402
from search_space.space import DEFAULT_SPACE, SearchSpace, space_violations  # noqa: E402


def test_strides_are_repaired_to_two_stride_2_blocks_from_the_first_stride_1_blocks():
    assert repaired_strides([1, 1, 1]) == [2, 2, 1]
    assert repaired_strides([1, 2, 1]) == [2, 2, 1]
    assert repaired_strides([2, 1, 2, 1]) == [2, 1, 2, 1]
    assert repaired_strides([2, 2, 2]) == [2, 2, 2]


@pytest.mark.parametrize("space", [DEFAULT_SPACE, SearchSpace.from_overrides(
    {"input_size": {"low": 41, "high": 47}, "num_blocks": {"low": 3, "high": 5}, "strides": [1, 2],
     "activations": ["relu6"], "kernel_size": {"low": 3, "high": 5}})], ids=["default", "narrowed"])
def test_every_tpe_draw_is_a_valid_genome_of_the_space_and_a_draw_of_fixed_values_is_always_the_same_genome(space):
    study = new_study(seed=3, n_startup_trials=5)
    lengths, genomes = set(), []
    for _ in range(40):
        trial = study.ask()
        genome = suggest_genome(trial, space)
        genomes.append(genome)
        assert space_violations(genome, space) == []
        assert Genome.from_canonical(genome.canonical()) == genome
        lengths.add(len(genome.blocks))
        study.tell(trial, float(len(genome.blocks)))  # anything: TPE then models the draws
    assert len(lengths) > 1  # the number of blocks varies, and with it which parameters exist
    for trial, genome in zip(study.trials[-5:], genomes[-5:], strict=True):  # the genome is a function of the draw
        assert suggest_genome(optuna.trial.FixedTrial(trial.params), space) == genome


def _trainer(calls: list[Genome]):
    def train(genome: Genome) -> Trained:
        calls.append(genome)
        return Trained(penalty=1.0 / len(genome.blocks), val_mean=0.5, images=100)
    return train


def test_an_infeasible_proposal_is_told_as_infeasible_and_neither_trained_nor_counted():
    limits = Limits.on(STM32F746G_DISCO, flops_threshold=6_700_000)  # ×0.5: under most draws, many infeasible
    calls: list[Genome] = []
    study = new_study(seed=0)
    steps, counts = tpe_run(study, DEFAULT_SPACE, limits, _trainer(calls), n_trained=4, max_proposals=2000)
    assert counts["trained"] == 4 == len(calls) == sum(s.kind == TRAINED for s in steps)
    assert counts["infeasible"] == sum(s.kind == REJECTED for s in steps) > 0
    assert counts["proposals"] == len(steps) == len(study.trials)
    assert all(limits.violation(g) is None for g in calls)
    for step, trial in zip(steps, study.trials, strict=True):
        broken = sum(v for v in trial.constraints.values() if v > 0) if trial.constraints else 0.0
        assert (broken > 0) == (step.kind == REJECTED)
        assert trial.state == optuna.trial.TrialState.COMPLETE
    assert sum(s.images for s in steps if s.kind == TRAINED) == 400


def test_a_repeated_proposal_reuses_its_result_for_nothing_and_the_proposals_are_bounded():
    space = SearchSpace.from_overrides({"input_size": {"low": 32, "high": 32}, "num_blocks": {"low": 2, "high": 2},
                                        "expand_filters": {"low": 8, "high": 8}, "filters": {"low": 8, "high": 8},
                                        "head_filters": {"low": 4, "high": 4}, "kernel_size": {"low": 3, "high": 3},
                                        "activations": ["relu6"], "strides": [2]})  # one genome in all
    calls: list[Genome] = []
    steps, counts = tpe_run(new_study(seed=0), space, Limits.on(STM32F746G_DISCO, 10**9), _trainer(calls),
                            n_trained=3, max_proposals=5)
    assert len(calls) == counts["trained"] == 1
    assert counts == {"proposals": 5, "infeasible": 0, "repeated": 4, "trained": 1}
    assert [s.kind for s in steps] == [TRAINED, *[CACHED] * 4] and all(s.penalty is None for s in steps[1:])
