"""BENCHMARKS.md's cost tables and the issue's goals, from a hand-made ``bench_cost`` record."""

from __future__ import annotations

import json
from typing import Any

from benchmarks import tables
from benchmarks.table_cost import cost_rows, goal_lines, rank_rows

MULTIPLIERS = [0.5, 2.0]
BEST = "predictor+sampled"


def _run(multiplier: float, total: int, test: float, checkpoints: list[tuple[int, float]],
         predictor: dict[str, Any] | None = None) -> dict[str, Any]:
    return {"multiplier": multiplier, "budget": {"spent": total, "reused": 0, "total": total, "prior": 0},
            "checkpoints": [{"budget": b, "test_mean": t} for b, t in checkpoints] + [{"budget": total,
                                                                                      "test_mean": test}],
            "retrained": {"test_accuracy": {"mean": test}}, "best_mflops": 1.0,
            "predictor": predictor or {"tau": None, "n": 0, "tau_after_50": None, "n_after_50": 0},
            "proxies": {"synflow": {"rho": 0.3, "n": 8}} if predictor else {}}


def _search(config: str, seed: int, runs: list[dict[str, Any]], prior: int | None = None) -> dict[str, Any]:
    search = {"config": config, "seed": seed, "runs": runs}
    if prior is not None:
        search["prior"] = {"config": "default", "runs": [{"multiplier": m, "budget": {"total": prior}}
                                                         for m in MULTIPLIERS]}
    return search


def _record() -> dict[str, Any]:
    searches = []
    tau = {"tau": 0.6, "n": 8, "tau_after_50": 0.55, "n_after_50": 4}
    for seed in range(5):
        searches += [
            _search("default", seed, [_run(m, 1000, 0.50, [(250, 0.40)]) for m in MULTIPLIERS]),
            _search("random", seed, [_run(m, 1000, 0.55 + 0.01 * seed, [(250, 0.45)]) for m in MULTIPLIERS]),
            _search("tpe", seed, [_run(m, 1000, 0.52, [(250, 0.45)]) for m in MULTIPLIERS]),
            _search(BEST, seed, [_run(0.5, 1000, 0.70, [(200, 0.60)], tau),
                                 _run(2.0, 1000, 0.70, [(200, 0.60 if seed < 4 else 0.45)], tau)]),
            _search("warm", seed, [_run(m, 500, 0.50, [(100, 0.50)]) for m in MULTIPLIERS], prior=1000),
        ]
    return {"benchmark": "cost", "command": ["python", "-m", "benchmarks.bench_cost", "--seeds", "5"],
            "commit": "abcdef1234", "machine": {"cpus": 2, "platform": "Linux", "python": "3.11",
                                                "load_average_at_start": [1.0, 1.0, 1.0]},
            "settings": {"seeds": 5, "multipliers": MULTIPLIERS,
                         "configs": ["default", "random", "tpe", BEST, "warm", "prune"]},
            "finished": True, "wall_s": 60.0, "searches": searches}


def test_a_row_per_configuration_and_threshold_with_reach_shares_of_the_defaults_budget():
    rows = {tuple(line.split(" | ")[:2]): line for line in cost_rows(_record())[2:]}
    assert rows[(f"| `{BEST}`", "0.5")] == (f"| `{BEST}` | 0.5 | 5 | 0.700 ± 0.000 | +0.200 ± 0.000 | 1,000 | 100% "
                                            "| 5/5 at 20% | 5/5 | 1.00 ± 0.00 |")
    assert "| 5/5 at 36% | 4/5 |" in rows[(f"| `{BEST}`", "2")]  # seed 4 reached only at its end
    assert "| 500 (+ 1,000 earlier) | 50% | 5/5 at 10% | 5/5 |" in rows[("| `warm`", "0.5")]
    assert "| - | 1,000 | 100% | 5/5 at 100% | 0/5 |" in rows[("| `default`", "0.5")]  # its own end reaches it
    assert not any("prune" in key[0] for key in rows)  # configured but never ran


def test_the_goals_are_judged_against_the_spread_and_the_best_configuration_named():
    lines = goal_lines(_record())
    best = next(line for line in lines if line.startswith(f"- `{BEST}`"))
    assert "**met** (×0.5 5/5, ×2 4/5)" in best
    assert "beats random and TPE beyond the spread at every threshold: **met**" in best
    assert "random ×0.5 +0.130 ± 0.016 (beats)" in best and "tpe ×2 +0.180 ± 0.000 (beats)" in best
    warm = next(line for line in lines if line.startswith("- `warm`"))
    assert "counting its earlier search too, it spent 150% of the default's budget" in warm
    assert "random ×0.5 -0.070 ± 0.016 (behind)" in warm and "**missed** (random" in warm
    assert f"- Best configuration: `{BEST}` (2 of the 2 goals above met" in "\n".join(lines)
    assert ("- Highest mean retrained test mean, of every configuration: `predictor+sampled` 0.700, `random` 0.570, "
            "`tpe` 0.520, `default` 0.500, `warm` 0.500.") in lines
    assert lines[-1] == "- The predictor's τ after 50 trained candidates ≥ 0.5: **met** (0.550, mean over 10 runs)."


def test_a_configuration_ahead_within_the_spread_is_not_said_to_beat():
    record = _record()
    for s in record["searches"]:
        if s["config"] == "tpe":
            for run in s["runs"]:
                run["retrained"]["test_accuracy"]["mean"] = 0.70 + (-0.1 if s["seed"] == 0 else 0.01)
    best = next(line for line in goal_lines(record) if line.startswith(f"- `{BEST}`"))
    assert "tpe ×0.5 +0.012 ± 0.049 (ahead within the spread)" in best
    assert "beyond the spread at every threshold: **missed**" in best


def test_the_rank_table_gives_the_predictors_tau_and_the_proxies_rho_over_runs():
    lines = rank_rows(_record())
    assert lines[2] == (f"| `{BEST}` | 0.600 ± 0.000 (10) | 80 | 0.550 ± 0.000 (10) | 40 "
                        "| synflow 0.300 ± 0.000 (10), 80 |")
    assert len(lines) == 3
    empty = _record()
    empty["searches"] = [s for s in empty["searches"] if s["config"] != BEST]
    assert rank_rows(empty) == ["No run's children carried predictions or proxies."]


def test_the_table_comes_from_the_newest_cost_results_and_says_how_much_ran(tmp_path):
    (tmp_path / "cost-20260101-0000.json").write_text(json.dumps(_record() | {"searches": []}))
    (tmp_path / "cost-20260102-0000.json").write_text(json.dumps(_record()))
    text = tables.tables(tmp_path)["cost"]
    assert "cost-20260102-0000.json" in text and "25 of 30 searches done" in text and "the run finished" in text
    assert text.index("| configuration | × |") < text.index("| configuration | predictor τ") < text.index("Goals")


def test_a_resumed_record_names_the_file_and_commit_its_kept_searches_came_from(tmp_path):
    record = _record()
    for s in record["searches"][:3]:
        s["from"] = "cost-20260101-0000.json"
    record["resumes"] = {"file": "cost-20260101-0000.json", "commit": "0123456789", "dirty": False,
                         "command": ["python", "-m", "benchmarks.bench_cost", "--seeds", "2"], "started_utc": "t"}
    (tmp_path / "cost-20260102-0000.json").write_text(json.dumps(record))
    text = tables.tables(tmp_path)["cost"]
    assert ("3 of its searches were kept from `benchmarks/results/cost-20260101-0000.json` "
            "(`benchmarks.bench_cost --seeds 2`, commit `0123456`)") in text
