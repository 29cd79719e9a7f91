"""BENCHMARKS.md's proxies table, from a ``benchmarks.bench_proxies`` record: per score (the two zero-cost proxies,
then Flops and parameters as baselines), Spearman ρ and Kendall τ with the trained validation accuracy and their
bootstrap 95 % intervals (:func:`benchmarks.bench_proxies.correlations`), and its Spearman ρ with the parameter
count (how much of it is network size); then what the genomes' accuracies and the proxies' times were."""

from __future__ import annotations

import statistics
from typing import Any

from benchmarks.bench_proxies import SCORES, TARGET, correlations, spearman

LABELS = {"synflow": "synflow", "naswot": "NASWOT", "flops": "Flops (baseline)", "params": "parameters (baseline)"}


def _interval(value: float, bounds: list[float]) -> str:
    return f"{value:+.2f} [{bounds[0]:+.2f}, {bounds[1]:+.2f}]"


def proxies_rows(record: dict[str, Any]) -> list[str]:
    """The table and, under it, the accuracies' spread and the proxies' median times."""
    rows = record["genomes"]
    lines = ["| score | genomes | **Spearman ρ** with accuracy [95 %] | **Kendall τ** with accuracy [95 %] "
             "| Spearman ρ with parameters |", "|---|---|---|---|---|"]
    for score in SCORES:
        c, with_params = correlations(rows, score), spearman(rows, score, "params")
        size = "-" if with_params is None else f"{with_params:+.2f}"
        if c is None:
            lines.append(f"| {LABELS[score]} | {sum(r.get(score) is not None for r in rows)} | - | - | {size} |")
            continue
        lines.append(f"| {LABELS[score]} | {c['n']} | {_interval(c['spearman'], c['spearman_95'])} "
                     f"| {_interval(c['kendall'], c['kendall_95'])} | {size} |")
    accuracies = [r[TARGET] for r in rows if r.get(TARGET) is not None]
    if not accuracies:
        return lines
    majority = sum(abs(a - 1 / 3) < 1e-9 for a in accuracies)
    times = {name: [r["proxy_ms"][name] for r in rows] for name in ("synflow", "naswot")}
    spread = {name: f"{statistics.median(ms):.0f} ms ({min(ms):.0f}–{max(ms):.0f})" for name, ms in times.items()}
    share = sum(map(sum, times.values())) / 1e3 / sum(r["train_seconds"] for r in rows)
    mflops = [r["flops"] / 1e6 for r in rows]
    return [*lines, "",
            f"Trained mean accuracy {min(accuracies):.3f}–{max(accuracies):.3f} (median "
            f"{statistics.median(accuracies):.3f}; {majority} of {len(accuracies)} at 0.333, the majority class "
            f"only); {min(mflops):.1f}–{max(mflops):.1f} MFlops. Time per network, one thread, median (range): "
            f"synflow {spread['synflow']}, NASWOT {spread['naswot']}; training "
            f"{statistics.median(r['train_seconds'] for r in rows):.0f} s; both proxies together "
            f"{100 * share:.2f} % of the training time."]


def proxies_source(record: dict[str, Any], name: str, source: Any) -> str:
    """The line under the table: ``source(record, name, done)`` (:func:`benchmarks.tables._searches_source`)."""
    settings = record["settings"]
    return source(record, name, f"{len(record['genomes'])} of {settings['genomes']} genomes of "
                                f"×{settings['band'][0]:g}–×{settings['band'][1]:g} trained {settings['epochs']} "
                                f"epochs each")
