"""BENCHMARKS.md's pareto table, from a ``benchmarks.bench_pareto`` record: per seed, both searches' budgets, the
hypervolume of the pareto search's retrained front and of the five threshold runs' retrained bests (test split, and
the search's validation errors), and how many of the five the front dominates; then their mean ± sd over seeds."""

from __future__ import annotations

import statistics
from typing import Any

from benchmarks.bench_pareto import comparisons


def _mean_sd(values: list[float], digits: int = 3) -> str:
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{statistics.mean(values):.{digits}f} ± {statistics.stdev(values):.{digits}f}"


def _budget(budget: dict[str, int]) -> str:
    """The total (images × epochs): spent, plus ``reused`` (another run's results) when there were any."""
    reused = f" ({budget['reused']:,} reused)" if budget.get("reused") else ""
    return f"{budget['total']:,}{reused}"


def pareto_rows(record: dict[str, Any]) -> list[str]:
    """The table: a row per seed both of whose searches finished, then the mean ± sd row and the goal's count."""
    compared = comparisons(record["searches"])
    lines = ["| seed | budget threshold (images × epochs) | budget pareto | pareto retrained (front) "
             "| **HV pareto (test)** | **HV threshold (test)** | pareto − threshold | threshold bests dominated "
             "| HV pareto (val) | HV threshold (val) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    fronts = {s["seed"]: s["front"] or {} for s in record["searches"] if s["kind"] == "pareto"}
    for c in compared:
        test, val, front = c["test"], c["val"], fronts.get(c["seed"], {})
        lines.append(f"| {c['seed']} | {_budget(c['budget']['threshold'])} | {_budget(c['budget']['pareto'])} "
                     f"| {test['pareto_networks']} ({front.get('front', '-')}) | {test['hv_pareto']:.3f} "
                     f"| {test['hv_threshold']:.3f} | {test['hv_pareto'] - test['hv_threshold']:+.3f} "
                     f"| {test['dominated']}/{test['threshold_bests']} | {val['hv_pareto']:.3f} "
                     f"| {val['hv_threshold']:.3f} |")
    if compared:
        def of(error: str, key: str) -> list[float]:
            return [float(c[error][key]) for c in compared]

        differences = [p - t for p, t in zip(of("test", "hv_pareto"), of("test", "hv_threshold"), strict=True)]
        lines.append(f"| mean ± sd ({len(compared)} seeds) | | | | {_mean_sd(of('test', 'hv_pareto'))} "
                     f"| {_mean_sd(of('test', 'hv_threshold'))} | {_mean_sd(differences)} "
                     f"| {_mean_sd(of('test', 'dominated'), 1)} | {_mean_sd(of('val', 'hv_pareto'))} "
                     f"| {_mean_sd(of('val', 'hv_threshold'))} |")
    met = sum(c["test"]["hv_pareto"] >= c["test"]["hv_threshold"] for c in compared)
    return [*lines, "", f"HV pareto ≥ HV threshold (test) in {met} of {len(compared)} seeds."]


def pareto_source(record: dict[str, Any], name: str, source: Any) -> str:
    """The line under the table: ``source(record, name, done)`` (:func:`benchmarks.tables._searches_source`)."""
    planned = 2 * record["settings"]["seeds"]
    return source(record, name, f"{len(record['searches'])} of {planned} searches done")
