"""BENCHMARKS.md's cost tables, from a ``benchmarks.bench_cost`` record, and the issue's goals judged on them.

Per configuration and threshold (:func:`cost_rows`): the retrained test mean accuracy of the run's final network,
its budget and its share of the default's (same seed and threshold), how many seeds reached the default's final
retrained test mean and at what share of the default's budget (:func:`benchmarks.cost_measures.reach` over the
record's checkpoints), and the paired difference to the default. :func:`rank_rows` gives the predictor's Kendall τ
and the proxies' Spearman ρ. :func:`goal_lines` judges the goals:

- **reach**: a configuration reaches the default's quality at no more than :data:`REACH_SHARE` of its budget at
  every threshold in at least :data:`REACH_SEEDS` of the seeds (4 of 5);
- **beats**: its paired difference in retrained test mean to ``random`` and to ``tpe`` is larger than the spread
  (sample sd) of that difference over seeds at every threshold; a positive mean within the spread is reported as
  such, never as a win;
- **τ**: the predictor's τ over children ranked by a predictor fitted on at least 50 trained candidates is at least
  :data:`TAU_GOAL`.

Figures over seeds are mean ± sample sd; "n/N" counts seeds.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from typing import Any

from benchmarks.cost_measures import TAU_AFTER, reach

DEFAULT = "default"
PEERS = ("random", "tpe")
REACH_SHARE = 0.25
REACH_SEEDS = 0.8
"""The share of the seeds (4 of 5) that must reach at every threshold."""
TAU_GOAL = 0.5


def _mean_sd(values: list[float], digits: int = 3, sign: bool = False) -> str:
    if not values:
        return "-"
    f = f"+.{digits}f" if sign else f".{digits}f"
    if len(values) == 1:
        return f"{values[0]:{f}}"
    return f"{statistics.mean(values):{f}} ± {statistics.stdev(values):.{digits}f}"


def _runs(record: dict[str, Any], config: str, multiplier: float) -> dict[int, dict[str, Any]]:
    """seed → the run of ``config`` at ``multiplier`` (with the search's prior, if any, as ``_prior``)."""
    out = {}
    for s in record["searches"]:
        if s["config"] != config:
            continue
        for run in s["runs"]:
            if run["multiplier"] == multiplier:
                prior = next((p for p in (s.get("prior") or {}).get("runs", []) if p["multiplier"] == multiplier), None)
                out[s["seed"]] = run | {"_prior": prior}
    return out


def _test_mean(run: dict[str, Any]) -> float | None:
    value = (run.get("retrained") or {}).get("test_accuracy", {}).get("mean")
    return None if value is None else float(value)


def configs_of(record: dict[str, Any]) -> list[str]:
    """The record's configurations in its own order (those that ran)."""
    ran = {s["config"] for s in record["searches"]}
    return [c for c in record["settings"]["configs"] if c in ran]


def measures(record: dict[str, Any], config: str, multiplier: float) -> dict[str, Any]:
    """Of ``config`` at ``multiplier``, seed by seed against the default's run of the same seed: test means, budgets,
    shares of the default's budget, reach shares (``None``: not reached) and paired differences."""
    runs, default = _runs(record, config, multiplier), _runs(record, DEFAULT, multiplier)
    out: dict[str, Any] = {"seeds": sorted(runs), "test": [], "budget": [], "share": [], "prior": [], "reach": {},
                           "diff": [], "mflops": [], "with_prior": []}
    for seed, run in sorted(runs.items()):
        mean = _test_mean(run)
        if mean is not None:
            out["test"].append(mean)
            out["mflops"].append(float(run["best_mflops"]))
        out["budget"].append(float(run["budget"]["total"]))
        if run["_prior"] is not None:
            out["prior"].append(float(run["_prior"]["budget"]["total"]))
        base = default.get(seed)
        if base is None or not base["budget"]["total"]:
            continue
        target = _test_mean(base)
        out["share"].append(run["budget"]["total"] / base["budget"]["total"])
        if run["_prior"] is not None:
            out["with_prior"].append((run["budget"]["total"] + run["_prior"]["budget"]["total"])
                                     / base["budget"]["total"])
        point = reach(run["checkpoints"], target)
        out["reach"][seed] = None if point is None else point["budget"] / base["budget"]["total"]
        if mean is not None and target is not None:
            out["diff"].append(mean - target)
    return out


def _reached(m: dict[str, Any]) -> str:
    got = [share for share in m["reach"].values() if share is not None]
    within = sum(share <= REACH_SHARE + 1e-12 for share in got)
    at = f" at {statistics.mean(got):.0%}" if got else ""
    return f"{len(got)}/{len(m['reach'])}{at} | {within}/{len(m['reach'])}"


def cost_rows(record: dict[str, Any]) -> list[str]:
    """The main table: a row per configuration and threshold that ran."""
    lines = ["| configuration | × | seeds | **test mean** | − default (paired) | budget (img × ep) "
             f"| budget / default's | reached default's test mean: seeds, mean share of its budget "
             f"| reached at ≤ {REACH_SHARE:.0%} "
             "| best MFlops |", "|---|---|---|---|---|---|---|---|---|---|"]
    for config in configs_of(record):
        for multiplier in record["settings"]["multipliers"]:
            m = measures(record, config, multiplier)
            if not m["seeds"]:
                continue
            prior = f" (+ {statistics.mean(m['prior']):,.0f} earlier)" if m["prior"] else ""
            share = f"{statistics.mean(m['share']):.0%}" if m["share"] else "-"
            lines.append(f"| `{config}` | {multiplier:g} | {len(m['seeds'])} | {_mean_sd(m['test'])} "
                         f"| {_mean_sd(m['diff'], sign=True) if config != DEFAULT else '-'} "
                         f"| {statistics.mean(m['budget']):,.0f}{prior} | {share} | {_reached(m)} "
                         f"| {_mean_sd(m['mflops'], 2)} |")
    return lines


def _values(record: dict[str, Any], config: str, pick: Callable[[dict[str, Any]], Any]) -> list[float]:
    out = []
    for s in record["searches"]:
        if s["config"] == config:
            for run in s["runs"]:
                value = pick(run)
                if isinstance(value, (int, float)) and not math.isnan(value):
                    out.append(float(value))
    return out


def _proxy(record: dict[str, Any], config: str, name: str) -> str:
    """Proxy ``name``'s ρ over ``config``'s runs: ``name mean ± sd (runs), children``."""
    def of(key: str) -> list[float]:
        return _values(record, config, lambda r: ((r.get("proxies") or {}).get(name) or {}).get(key))

    rhos = of("rho")
    return f"{name} {_mean_sd(rhos)} ({len(rhos)}), {sum(of('n')):,.0f}"


def rank_rows(record: dict[str, Any]) -> list[str]:
    """The rank-correlation table: per configuration with predictions or proxies, τ and ρ over its runs."""
    after = f"tau_after_{TAU_AFTER}"
    lines = ["| configuration | predictor τ (runs) | children | τ after fitting on "
             f"{TAU_AFTER} (runs) | children | proxy: Spearman ρ (runs), children |", "|---|---|---|---|---|---|"]
    for config in configs_of(record):
        taus = _values(record, config, lambda r: (r.get("predictor") or {}).get("tau"))
        late = _values(record, config, lambda r: (r.get("predictor") or {}).get(after))
        n = sum(_values(record, config, lambda r: (r.get("predictor") or {}).get("n")))
        n_late = sum(_values(record, config, lambda r: (r.get("predictor") or {}).get(f"n_after_{TAU_AFTER}")))
        names = sorted({k for s in record["searches"] if s["config"] == config for r in s["runs"]
                        for k in (r.get("proxies") or {})})
        proxies = "; ".join(_proxy(record, config, name) for name in names)
        if n or names:
            lines.append(f"| `{config}` | {_mean_sd(taus)} ({len(taus)}) | {n:,.0f} | {_mean_sd(late)} ({len(late)}) "
                         f"| {n_late:,.0f} | {proxies or '-'} |")
    if len(lines) == 2:
        return ["No run's children carried predictions or proxies."]
    return lines


def _beats(record: dict[str, Any], config: str, peer: str, multiplier: float) -> tuple[str, bool]:
    """Whether ``config`` beats ``peer`` at ``multiplier`` beyond the spread: a phrase and the verdict."""
    ours = {seed: _test_mean(run) for seed, run in _runs(record, config, multiplier).items()}
    theirs = {seed: _test_mean(run) for seed, run in _runs(record, peer, multiplier).items()}
    diffs = [a - b for seed, a in ours.items() if a is not None and (b := theirs.get(seed)) is not None]
    if not diffs:
        return f"×{multiplier:g} no paired seeds", False
    mean = statistics.mean(diffs)
    if len(diffs) == 1:
        verdict = "ahead in one seed: no spread" if mean > 0 else "behind"
    else:
        verdict = "beats" if mean > statistics.stdev(diffs) else ("ahead within the spread" if mean > 0 else "behind")
    return f"×{multiplier:g} {_mean_sd(diffs, sign=True)} ({verdict})", verdict == "beats"


def goals_of(record: dict[str, Any], config: str) -> dict[str, Any]:
    """``config``'s goals: per threshold the seeds that reached within :data:`REACH_SHARE` (of how many, how many
    needed), the comparisons with the peers, whether each goal is met, and its mean retrained test mean."""
    multipliers = record["settings"]["multipliers"]
    counts: list[tuple[float, int, int, int]] = []
    tests: list[float] = []
    with_prior: list[float] = []
    for multiplier in multipliers:
        m = measures(record, config, multiplier)
        within = sum(s is not None and s <= REACH_SHARE + 1e-12 for s in m["reach"].values())
        counts.append((multiplier, within, len(m["reach"]), math.ceil(REACH_SEEDS * len(m["reach"]) - 1e-9)))
        tests += m["test"]
        with_prior += m["with_prior"]
    beats = [(peer, *_beats(record, config, peer, m)) for peer in PEERS for m in multipliers
             if any(s["config"] == peer for s in record["searches"])]
    return {"counts": counts, "beats": beats, "test": statistics.mean(tests) if tests else None,
            "reach_met": bool(counts) and all(n and w >= need for _, w, n, need in counts),
            "beat_met": bool(beats) and all(ok for _, _, ok in beats),
            "with_prior": statistics.mean(with_prior) if with_prior else None}


def _goal_line(config: str, goals: dict[str, Any]) -> str:
    reach_text = ", ".join(f"×{m:g} {w}/{n}" + (f" (short by {need - w})" if w < need else "")
                           for m, w, n, need in goals["counts"])
    prior = "" if goals["with_prior"] is None else \
        f"; counting its earlier search too, it spent {goals['with_prior']:.0%} of the default's budget"
    beat_text = "; ".join(f"{peer} {text}" for peer, text, _ in goals["beats"]) or "no peer ran"
    return (f"- `{config}`: reaches the default's test mean within {REACH_SHARE:.0%} of its budget at every "
            f"threshold in ≥ {REACH_SEEDS:.0%} of the seeds: **{'met' if goals['reach_met'] else 'missed'}** "
            f"({reach_text}{prior}); beats random and TPE beyond the spread at every threshold: "
            f"**{'met' if goals['beat_met'] else 'missed'}** ({beat_text}).")


def _judged(record: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The goals of every configuration the record ran but the default and the peers."""
    return {c: goals_of(record, c) for c in configs_of(record) if c != DEFAULT and c not in PEERS}


def best_configuration(record: dict[str, Any], judged: dict[str, dict[str, Any]] | None = None) -> str | None:
    """The configuration the record shows best (``None`` when it ran only the default and the peers): most goals
    met, then most thresholds reached within :data:`REACH_SHARE` in enough seeds, then the highest mean retrained
    test mean. The demo runs it (``affnas.demo.DEMO_BASIS``, checked against the newest record by a test)."""
    judged = _judged(record) if judged is None else judged
    if not judged:
        return None

    def key(config: str) -> tuple[int, int, float]:
        g = judged[config]
        return (int(g["reach_met"]) + int(g["beat_met"]), sum(w >= need for _, w, _, need in g["counts"]),
                g["test"] if g["test"] is not None else -1.0)

    return max(judged, key=key)


def mean_test(record: dict[str, Any], config: str) -> float | None:
    """``config``'s retrained test mean, averaged over every threshold and seed it ran."""
    values = _values(record, config, _test_mean)
    return statistics.mean(values) if values else None


def goal_lines(record: dict[str, Any]) -> list[str]:
    """The goals judged, a line per configuration (the default and the peers apart), the best configuration (most
    goals met, then most thresholds reached, then the highest mean test mean), then the predictor's τ."""
    judged = _judged(record)
    lines = [_goal_line(config, goals) for config, goals in judged.items()]
    best = best_configuration(record, judged)
    if best is not None:
        met = int(judged[best]["reach_met"]) + int(judged[best]["beat_met"])
        lines.append(f"- Best configuration: `{best}` ({met} of the 2 goals above met; mean retrained test mean "
                     f"{judged[best]['test'] or 0:.3f} over every threshold and seed).")
    lines.append(_highest_line(record))
    late = [v for c in configs_of(record) for v in _values(record, c, lambda r: (r.get("predictor") or {}).get(
        f"tau_after_{TAU_AFTER}"))]
    tau = f"{statistics.mean(late):.3f}, mean over {len(late)} runs" if late else "no run had one"
    tau_met = "met" if late and statistics.mean(late) >= TAU_GOAL else "missed"
    lines.append(f"- The predictor's τ after {TAU_AFTER} trained candidates ≥ {TAU_GOAL}: **{tau_met}** ({tau}).")
    return lines


def _highest_line(record: dict[str, Any]) -> str:
    """Which configuration of all (the default and the peers too) has the highest mean retrained test mean, over
    every threshold and seed it ran (a mean over unequal seeds when the run is unfinished: said so)."""
    means = {c: m for c in configs_of(record) if (m := mean_test(record, c)) is not None}
    if not means:
        return "- No configuration has a retrained test mean yet."
    ordered = sorted(means, key=means.__getitem__, reverse=True)
    return ("- Highest mean retrained test mean, of every configuration: " + ", ".join(
        f"`{c}` {means[c]:.3f}" for c in ordered) + ".")


def cost_source(record: dict[str, Any], name: str, source: Any) -> str:
    """The line under the tables: ``source(record, name, done)`` (:func:`benchmarks.tables._searches_source`)."""
    planned = len(record["settings"]["configs"]) * record["settings"]["seeds"]
    line = source(record, name, f"{len(record['searches'])} of {planned} searches done")
    resumed = record.get("resumes")
    if resumed:
        kept = sum(s.get("from") is not None for s in record["searches"])
        line += (f" {kept} of its searches were kept from `benchmarks/results/{resumed['file']}` "
                 f"(`{' '.join(resumed['command'][2:])}`, commit `{resumed['commit'][:7]}`), run with the same "
                 "settings (`--resume`).")
    return line


def cost_table(record: dict[str, Any], name: str, source: Any) -> str:
    """Everything between the cost table's markers: both tables, the goals and the source line."""
    return "\n".join([*cost_rows(record), "", *rank_rows(record), "", "Goals (issue 23):", "", *goal_lines(record),
                      "", cost_source(record, name, source)])


def demo_figure(record: dict[str, Any], config: str) -> str:
    """The figure the demo prints for running ``config``: its mean retrained test mean over every threshold and
    seed, and the default's and the peers' (``affnas.demo.DEMO_BASIS_FIGURE``)."""
    def mean(c: str) -> str:
        m = mean_test(record, c)
        return "-" if m is None else f"{m:.3f}"

    seeds = len({s["seed"] for s in record["searches"] if s["config"] == config})
    others = [f"{c} {mean(c)}" for c in PEERS if any(s["config"] == c for s in record["searches"])]
    return (f"retrained test mean {mean(config)} over {seeds} seeds × {len(record['settings']['multipliers'])} "
            f"thresholds, against {', '.join(others)} and the default {mean(DEFAULT)}")
