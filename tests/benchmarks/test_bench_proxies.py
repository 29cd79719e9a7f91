"""The proxies benchmark's pure parts: drawing genomes in a Flops band, rank correlations with bootstrap intervals,
and its table from a hand-made record."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from scipy import stats

from benchmarks import tables
from benchmarks.bench_proxies import _rank_pair, correlations, sample_band, spearman
from benchmarks.table_proxies import proxies_rows
from search_space.cost import genome_cost
from search_space.devices import flops_threshold
from search_space.space import in_search_space


def test_the_band_gives_distinct_default_space_genomes_within_it_reproducibly():
    low, high = flops_threshold(0.5), flops_threshold(1.0)
    genomes = sample_band(6, low, high, seed=3)
    assert len({g.hash() for g in genomes}) == 6
    assert all(in_search_space(g) and low <= genome_cost(g).flops <= high for g in genomes)
    assert [g.canonical() for g in sample_band(6, low, high, seed=3)] == [g.canonical() for g in genomes]
    with pytest.raises(ValueError, match="genomes: only 0 of 1"):
        sample_band(1, 1, 2, seed=0, max_draws=100)


def _rows(scores: list[float | None], accuracies: list[float]) -> list[dict[str, Any]]:
    return [{"synflow": s, "val_accuracy_mean": a} for s, a in zip(scores, accuracies, strict=True)]


def test_a_monotone_score_correlates_fully_and_a_reversed_one_negatively():
    accuracies = [0.3, 0.5, 0.4, 0.7, 0.6, 0.8]
    same = correlations(_rows([a * 10 for a in accuracies], accuracies), "synflow", bootstrap=200)
    reversed_ = correlations(_rows([-a for a in accuracies], accuracies), "synflow", bootstrap=200)
    assert same is not None and reversed_ is not None
    assert same["spearman"] == pytest.approx(1.0) and same["kendall"] == pytest.approx(1.0)
    assert same["spearman_95"] == pytest.approx([1.0, 1.0])
    assert reversed_["spearman"] == pytest.approx(-1.0) and reversed_["kendall_95"][1] == pytest.approx(-1.0)


def test_the_rank_correlations_are_scipys_with_ties():
    rng = np.random.default_rng(0)
    x, y = rng.integers(0, 5, 30).astype(float), rng.normal(size=30)
    rho, tau = _rank_pair(x, y)
    assert rho == pytest.approx(stats.spearmanr(x, y).statistic)
    assert tau == pytest.approx(stats.kendalltau(x, y).statistic)


def test_spearman_of_two_columns_leaves_out_rows_without_both():
    rows = [{"a": 1.0, "b": 3.0}, {"a": 2.0, "b": 2.0}, {"a": 3.0, "b": None}, {"a": 4.0, "b": 1.0}]
    assert spearman(rows, "a", "b") == pytest.approx(-1.0)
    assert spearman(rows[:2], "a", "b") is None


def test_the_interval_brackets_the_estimate_and_nulls_are_left_out():
    accuracies = [0.31, 0.52, 0.40, 0.66, 0.45, 0.71, 0.38, 0.59, 0.50, 0.62]
    scores: list[float | None] = [3.0, 2.0, 4.0, 8.0, 1.0, 9.0, 5.0, 6.0, None, 7.0]
    c = correlations(_rows(scores, accuracies), "synflow", bootstrap=500)
    assert c is not None and c["n"] == 9
    assert c["spearman_95"][0] < c["spearman"] < c["spearman_95"][1]
    assert c["kendall_95"][0] < c["kendall"] < c["kendall_95"][1]
    assert correlations(_rows(scores, accuracies), "synflow", bootstrap=500) == c  # seeded
    assert correlations(_rows([1.0, None, 2.0], [0.1, 0.2, 0.3]), "synflow") is None
    assert correlations(_rows([1.0, 2.0, 3.0], [0.5, 0.5, 0.5]), "synflow") is None


def _record(n: int) -> dict[str, Any]:
    genomes = [{"synflow": float(i), "naswot": float(-i), "flops": 10_000_000 + i, "params": 5,
                "val_accuracy_mean": 0.3 + 0.01 * i if i else 1 / 3, "proxy_ms": {"synflow": 10.0, "naswot": 30.0},
                "train_seconds": 50.0} for i in range(n)]
    return {"benchmark": "proxies", "command": ["python", "-m", "benchmarks.bench_proxies", "--genomes", "8"],
            "commit": "abcdef1234", "machine": {"cpus": 2, "platform": "Linux", "python": "3.11",
                                                "load_average_at_start": [1.0, 1.0, 1.0]},
            "settings": {"genomes": 8, "epochs": 2, "band": [0.5, 4.0]}, "finished": False, "wall_s": 60.0,
            "genomes": genomes}


def test_the_table_has_a_row_per_score_and_says_how_much_ran(tmp_path):
    lines = proxies_rows(_record(6))
    rows = [line for line in lines if line.startswith("| ")][1:]
    assert [r.split(" | ")[0] for r in rows] == ["| synflow", "| NASWOT", "| Flops (baseline)",
                                                 "| parameters (baseline)"]
    assert rows[1].startswith("| NASWOT | 6 | -")  # reversed: a negative ρ
    assert rows[0].endswith("| - |")  # every network has 5 parameters: no ranking by size
    assert rows[3] == "| parameters (baseline) | 6 | - | - | - |"
    assert "1 of 6 at 0.333" in lines[-1] and "synflow 10 ms (10–10), NASWOT 30 ms (30–30)" in lines[-1]
    assert "training 50 s; both proxies together 0.08 % of the training time" in lines[-1]
    (tmp_path / "proxies-20260101-0000.json").write_text(json.dumps(_record(6)))
    text = tables.tables(tmp_path)["proxies"]
    assert "6 of 8 genomes of ×0.5–×4 trained 2 epochs each" in text and "had not finished" in text
