"""The pure parts of the Pareto benchmark: the matched budget and the comparison in one objective space."""

from __future__ import annotations

from typing import Any

import pytest

from benchmarks.bench_pareto import compare, comparisons, matched_generations, order

SPACE = {"ideal": [0.0, 0.0, 0.0], "reference": [1.0, 1.0, 100.0]}
BUDGET = {"spent": 900, "reused": 100, "total": 1000, "planned": 1000}


def _net(test_error: float | None, latency_s: float, arena: int, val_error: float = 0.9) -> dict[str, Any]:
    return {"test_error": test_error, "val_error": val_error, "predicted_latency_s": latency_s,
            "predicted_arena_bytes": arena}


def _search(kind: str, seed: int, networks: list[dict[str, Any]]) -> dict[str, Any]:
    return {"kind": kind, "seed": seed, "budget": BUDGET, "space": SPACE, "networks": networks, "front": None}


def test_the_pareto_search_gets_as_many_generations_as_all_threshold_runs_together():
    assert matched_generations(5, 3) == 15
    assert matched_generations(1, 4) == 4
    with pytest.raises(ValueError, match="runs and generations"):
        matched_generations(0, 3)


def test_both_searches_of_a_seed_run_side_by_side():
    assert order(2) == [("threshold", 0), ("pareto", 0), ("threshold", 1), ("pareto", 1)]


def test_hypervolumes_and_dominated_bests_are_taken_in_the_pareto_runs_space():
    pareto = _search("pareto", 0, [_net(0.5, 0.5, 50)])
    threshold = _search("threshold", 0, [_net(0.6, 0.6, 60), _net(0.2, 0.9, 90), _net(0.4, 0.4, 40)])
    c = compare(threshold, pareto)
    assert c["test"]["hv_pareto"] == pytest.approx(0.5 ** 3)
    # the boxes of (0.2, 0.9, 90) and (0.4, 0.4, 40) overlap in [0.4, 1] × [0.9, 1] × [90, 100]; (0.6, 0.6, 60) adds 0
    assert c["test"]["hv_threshold"] == pytest.approx(0.8 * 0.1 * 0.1 + 0.6 ** 3 - 0.6 * 0.1 * 0.1)
    assert c["test"]["dominated"] == 1  # only (0.6, 0.6, 60): (0.4, ...) is better, (0.2, ...) more accurate
    assert c["test"]["threshold_bests"] == 3
    assert c["budget"] == {"threshold": BUDGET, "pareto": BUDGET}


def test_the_validation_comparison_uses_the_search_errors_and_a_network_not_retrained_counts_for_nothing():
    pareto = _search("pareto", 0, [_net(None, 0.5, 50, val_error=0.1)])
    threshold = _search("threshold", 0, [_net(0.6, 0.6, 60, val_error=0.2)])
    c = compare(threshold, pareto)
    assert c["test"]["hv_pareto"] == 0.0 and c["test"]["pareto_networks"] == 0 and c["test"]["dominated"] == 0
    assert c["val"]["dominated"] == 1
    assert c["val"]["hv_pareto"] == pytest.approx(0.9 * 0.5 * 0.5)


def test_only_seeds_with_both_searches_are_compared():
    searches = [_search("threshold", 1, [_net(0.5, 0.5, 50)]), _search("pareto", 0, [_net(0.5, 0.5, 50)]),
                _search("pareto", 1, [_net(0.5, 0.5, 50)])]
    assert [c["seed"] for c in comparisons(searches)] == [1]
