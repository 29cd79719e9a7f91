"""The strategies benchmark's plan: the first table's searches first, and equal budgets for halving."""

from __future__ import annotations

from benchmarks import bench_strategies as bench


def test_every_seed_of_the_first_tables_configurations_runs_before_the_halving_ones():
    todo = bench.order(list(bench.CONFIGS), 3)
    assert len(todo) == 3 * len(bench.CONFIGS)
    first = [config for config, _ in todo[: 3 * len(bench.FIRST_TABLE)]]
    assert set(first) == set(bench.FIRST_TABLE) and first.count("random") == 3
    assert todo[:4] == [(c, 0) for c in bench.FIRST_TABLE]


def test_a_halving_configuration_runs_the_generations_the_full_budget_buys():
    assert bench.generations_for(bench.CONFIGS["evolution/step"], 4, 3, 2) == 4
    assert bench.generations_for(bench.CONFIGS["evolution/halving"], 4, 3, 2) == 6  # 4 child-epochs a generation
    assert bench.generations_for(bench.CONFIGS["evolution/halving+inherit@40%"], 4, 3, 2) == 2
