"""BENCHMARKS.md's strategies and demo tables, made from the raw results committed under ``benchmarks/results/``.

Run from the repository root::

    .venv/bin/python -m benchmarks.tables            # rewrite the tables in BENCHMARKS.md
    .venv/bin/python -m benchmarks.tables --check    # exit 1 if BENCHMARKS.md is not what the results give

Each table sits between ``<!-- table:NAME:begin -->`` and ``<!-- table:NAME:end -->``; everything
between the two markers is replaced, nothing else is touched. The strategies and halving tables
come from the newest ``strategies-*.json`` (``benchmarks.bench_strategies``), the demo's tables
from the newest ``demo-*.json`` (``benchmarks/bench_demo.py``), its time table from every
``demo-*.json``, the board's file-size table from the newest ``tflm-*.json``
(``benchmarks/bench_tflm.py --results``), the fit table from the newest ``fit-*.json``
(``benchmarks.bench_fit``), the pareto table from the newest ``pareto-*.json`` (``benchmarks.bench_pareto``,
:mod:`benchmarks.table_pareto`), the cost table from the newest ``cost-*.json`` (``benchmarks.bench_cost``,
:mod:`benchmarks.table_cost`), the proxies table from the newest ``proxies-*.json`` (``benchmarks.bench_proxies``,
:mod:`benchmarks.table_proxies`), the dataset table from the newest ``dataset-*.json`` and the dataset runs table
from every one (``benchmarks.bench_dataset``, :mod:`benchmarks.table_dataset`), the scale tables from every
``scale-*.json`` (``benchmarks.bench_scale``, :mod:`benchmarks.table_scale`). Figures over seeds are mean ±
sample sd; the seeds column says how many there are.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from benchmarks.bench_strategies import FIRST_TABLE
from benchmarks.table_cost import cost_table
from benchmarks.table_dataset import dataset_runs, dataset_table
from benchmarks.table_demo import demo_times
from benchmarks.table_pareto import pareto_rows, pareto_source
from benchmarks.table_proxies import proxies_rows, proxies_source
from benchmarks.table_scale import scale_tables
from core.states import TFLiteStatus
from search_space.classes import ACCURACY_KEYS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DOC = ROOT / "BENCHMARKS.md"
DEFAULT_RESULTS = ROOT / "benchmarks" / "results"
DEFAULT_CONFIG = "evolution/step"
CLASSES = ACCURACY_KEYS
EXPORTED = TFLiteStatus.EXPORTED.value  # as metrics.json records it
MARKER = re.compile(r"(<!-- table:(?P<name>[a-z0-9-]+):begin -->\n)(?P<body>.*?)(<!-- table:(?P=name):end -->)",
                    re.DOTALL)


def _mean_sd(values: list[float], digits: int = 3) -> str:
    if not values:
        return "-"
    mean = statistics.mean(values)
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {statistics.stdev(values):.{digits}f}"


def _count(values: list[float]) -> str:
    return f"{statistics.mean(values):,.0f}" if values else "-"


def _accuracy(acc: dict[str, float] | None) -> str:
    return " / ".join(f"{acc[k]:.3f}" for k in CLASSES) if acc else "-"


def _kib(n: int | None) -> str:
    return "-" if n is None else f"{n / 1024:,.1f} KiB"


def _reach(curve: list[list[Any]], target: float) -> float | None:
    """The budget at which the best-so-far penalty first reaches ``target``."""
    return next((spent for spent, best in curve if best is not None and best <= target + 1e-12), None)


def _runs(record: dict[str, Any], config: str, multiplier: float) -> list[tuple[int, dict[str, Any]]]:
    """(seed, run) of ``config`` at ``multiplier`` that have a retrained best, by seed."""
    found = [(s["seed"], run) for s in record["searches"] if s["config"] == config for run in s["runs"]
             if run["multiplier"] == multiplier and "retrained" in run]
    return sorted(found, key=lambda pair: pair[0])


def _of(runs: Iterable[tuple[int, dict[str, Any]]], pick: Callable[[dict[str, Any]], Any]) -> list[float]:
    return [float(v) for v in (pick(run) for _, run in runs) if v is not None]


def strategy_rows(record: dict[str, Any], configs: Iterable[str]) -> list[str]:
    """The markdown table of ``configs`` in a strategies record."""
    multipliers = record["settings"]["multipliers"]  # the record's own, not today's code's
    default = {(seed, run["multiplier"]): run for seed, run in
               (pair for m in multipliers for pair in _runs(record, DEFAULT_CONFIG, m))}
    lines = ["| configuration | × | seeds | **test mean** | **test grasp** | retrained val mean | search val mean "
             "| budget (img × ep) | best net's weights saw: own + inherited | best MFlops | reached default's best |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for config in configs:
        for m in multipliers:
            runs = _runs(record, config, m)
            if not runs:
                continue
            reached = []
            for seed, run in runs:
                target = default.get((seed, m))
                if target is not None and target.get("search_penalty") is not None:
                    reached.append(_reach(run["curve"], target["search_penalty"]))
            got = [b for b in reached if b is not None]
            reach = f"{len(got)}/{len(reached)}" + (f" at {_count(got)}" if got else "")
            lines.append(
                f"| `{config}` | {m:g} | {len(runs)} "
                f"| {_mean_sd(_of(runs, lambda r: r['retrained']['test_accuracy']['mean']))} "
                f"| {_mean_sd(_of(runs, lambda r: r['retrained']['test_accuracy']['grasp']))} "
                f"| {_mean_sd(_of(runs, lambda r: r['retrained']['val_accuracy']['mean']))} "
                f"| {_mean_sd(_of(runs, lambda r: r['search_val']['mean']))} "
                f"| {_count(_of(runs, lambda r: r['budget']['total']))} "
                f"| {_count(_of(runs, lambda r: r['best_training']['own']))} + "
                f"{_count(_of(runs, lambda r: r['best_training']['inherited']))} "
                f"| {_mean_sd(_of(runs, lambda r: r['best_mflops']), 2)} | {reach} |")
    return lines


def strategy_source(record: dict[str, Any], name: str, configs: Iterable[str]) -> str:
    """The line under a strategies table: which file, commit, machine and how much of the run finished."""
    wanted = set(configs)
    settings = record["settings"]
    done = sum(s["config"] in wanted for s in record["searches"])
    planned = sum(c in wanted for c in settings["configs"]) * settings["seeds"]
    return _searches_source(record, name, f"{done} of these {planned} searches done")


def _searches_source(record: dict[str, Any], name: str, done: str) -> str:
    """Which file, command (``python -m MODULE ...``), commit and machine a search benchmark's record is of, ``done``
    (how many of its searches), and whether the run finished."""
    machine = record["machine"]
    load = ", ".join(f"{v:.1f}" for v in machine.get("load_average_at_start", []))
    wall = f"{record.get('wall_s', 0):,.0f} s"
    state = f"the run finished after {wall}" if record.get("finished") else \
        f"the file was written {wall} into the run, which had not finished"
    return (f"From `benchmarks/results/{name}` (`{' '.join(record['command'][2:])}`): commit "
            f"`{record['commit'][:7]}`, {machine['cpus']} CPUs ({machine['platform']}, Python {machine['python']}), "
            f"load average {load} at the start; {done}; {state}.")


def demo_runs(record: dict[str, Any]) -> list[str]:
    lines = ["| × | best genome | gen. | MFlops | peak RAM | final epochs (best) | test acc bg / grasp / dont / mean |",
             "|---|---|---|---|---|---|---|"]
    for run in record["runs"]:
        flops = f"{run['flops'] / 1e6:.2f}" if run["flops"] else "-"
        lines.append(f"| {run['multiplier']:g} | `{run['best']}` | {run['generation']} | {flops} "
                     f"| {_kib(run['peak_ram_bytes'])} | {run['epochs_run']} ({run['best_epoch']}) "
                     f"| {_accuracy(run['test_accuracy'])} |")
    return lines


def demo_tflite(record: dict[str, Any]) -> list[str]:
    sram, flash = record["search"].get("sram_bytes"), record["search"].get("device_flash_bytes")
    lines = ["| run | precision | TFLM arena | predicted arena | `.tflite` | fits (measured) "
             "| test acc bg / grasp / dont / mean |", "|---|---|---|---|---|---|---|"]
    for run in record["runs"]:
        tfl = run["tflite"]
        if tfl.get("status") != EXPORTED:
            lines.append(f"| ×{run['multiplier']:g} | - | {tfl.get('status')}: {tfl.get('reason')} | | | | |")
            continue
        for precision in ("fp32", "int8"):
            measured = tfl["measured"][precision]
            fits = sram is not None and flash is not None and measured["arena_bytes"] <= sram \
                and measured["flash_bytes"] <= flash
            label = f"×{run['multiplier']:g} ({run['flops'] / 1e6:.2f} MFlops)" if precision == "fp32" \
                else f"×{run['multiplier']:g}"
            lines.append(f"| {label} | {precision} | {_kib(measured['arena_bytes'])} "
                         f"| {_kib(tfl['predicted'][f'{precision}_arena_bytes'])} | {_kib(measured['flash_bytes'])} "
                         f"| {'yes' if fits else 'no'} | {_accuracy(tfl[precision]['test_accuracy'])} |")
    return lines


TFLITE_SIZE_GOAL = 0.02
"""Issue 22's goal for the file-size predictor: within 2 % of the real file."""


def tflite_size_rows(record: dict[str, Any]) -> list[str]:
    """The file-size table of a ``bench_tflm`` record: each predictor's ratio measured / predicted over its genomes."""
    genomes = record["genomes"]
    rows: list[tuple[str, Callable[[dict[str, Any]], tuple[int, int]]]] = [
        ("**fp32 `.tflite` / `predicted_tflite_bytes(…, \"fp32\")`**",
         lambda g: (g["fp32"]["measured"]["tflite_bytes"], g["fp32"]["predicted"]["tflite_bytes"])),
        ("**int8 `.tflite` / `predicted_tflite_bytes(…, \"int8\")`**",
         lambda g: (g["int8"]["measured"]["tflite_bytes"], g["int8"]["predicted"]["tflite_bytes"])),
        ("fp32 `.tflite` / contract `flash_bytes` (4 × params)",
         lambda g: (g["fp32"]["measured"]["tflite_bytes"], g["flash_bytes"])),
        ("int8 `.tflite` / `params`", lambda g: (g["int8"]["measured"]["tflite_bytes"], g["params"])),
    ]
    lines = ["| measured / predicted | genomes | median | min | max | mean abs. error | worst abs. error "
             f"| within {TFLITE_SIZE_GOAL:.0%} |", "|---|---|---|---|---|---|---|---|"]
    worst_lines = []
    for label, pick in rows:
        pairs = [pick(g) for g in genomes]
        ratios = [m / p for m, p in pairs]
        errors = [abs(p - m) / m for m, p in pairs]
        within = sum(e <= TFLITE_SIZE_GOAL for e in errors) / len(errors)
        lines.append(f"| {label} | {len(pairs)} | {statistics.median(ratios):.4f} | {min(ratios):.4f} "
                     f"| {max(ratios):.4f} | {statistics.mean(errors):.2%} | {max(errors):.2%} | {within:.0%} |")
    for precision in ("fp32", "int8"):
        def error(g: dict[str, Any], precision: str = precision) -> float:
            figures = g[precision]
            return float(abs(figures["predicted"]["tflite_bytes"] - figures["measured"]["tflite_bytes"])
                         / figures["measured"]["tflite_bytes"])

        worst = max(genomes, key=error)
        m, p = worst[precision]["measured"]["tflite_bytes"], worst[precision]["predicted"]["tflite_bytes"]
        worst_lines.append(f"{precision} `{worst['genome']}` ({m:,} bytes measured, {p:,} predicted)")
    sizes = {prec: [g[prec]["measured"]["tflite_bytes"] for g in genomes] for prec in ("fp32", "int8")}
    return [*lines, "", "Worst predictions: " + "; ".join(worst_lines) + ". Files measured: fp32 "
            f"{_kib(min(sizes['fp32']))} to {_kib(max(sizes['fp32']))}, int8 {_kib(min(sizes['int8']))} "
            f"to {_kib(max(sizes['int8']))}."]


def tflite_size_source(record: dict[str, Any], name: str) -> str:
    """The line under the file-size table: which file, command, commit, machine, and what failed."""
    machine = record["machine"]
    load = ", ".join(f"{v:.1f}" for v in machine.get("load_average_at_start") or [])
    failed = len(record["summary"].get("failures", []))
    wall = record["summary"].get("seconds", {}).get("wall_total")
    return (f"From `benchmarks/results/{name}` (`{' '.join(record['command'][1:])}`): commit "
            f"`{record['commit'][:7]}`, {machine['cpus']} CPUs ({machine['platform']}, Python {machine['python']}), "
            f"load average {load} at the start; {len(record['genomes'])} genomes converted and measured, "
            f"{failed} failed" + (f", {wall:,.0f} s." if wall is not None else "."))


def _fit_runs(record: dict[str, Any], precision: str, setting: str, multiplier: float | None = None
              ) -> list[tuple[int, dict[str, Any]]]:
    """(seed, run) of a fit record's searches at ``precision`` and constraints ``setting`` (at ``multiplier``, or
    every threshold), by seed then threshold."""
    found = [(s["seed"], run) for s in record["searches"] if (s["precision"], s["constraints"]) == (precision, setting)
             for run in s["runs"] if multiplier is None or run["multiplier"] == multiplier]
    return sorted(found, key=lambda pair: (pair[0], pair[1]["multiplier"]))


def _deliverable(run: dict[str, Any]) -> dict[str, Any]:
    return dict((run.get("final") or {}).get("deliverable") or {})


def _kib_range(values: list[int]) -> str:
    if not values:
        return "-"
    low, high = min(values), max(values)
    return _kib(low) if low == high else f"{low / 1024:,.1f}–{high / 1024:,.1f} KiB"


def fit_row(precision: str, setting: str, label: str, runs: list[tuple[int, dict[str, Any]]]) -> str:
    """One row of the fit table: the finals of ``runs`` that fit on their measured figures, their ranges."""
    delivered = [_deliverable(run) for _, run in runs]
    measured = [d for d in delivered if d.get("arena_bytes") is not None]
    fits = sum(d.get("fits_device") is True for d in delivered)
    share = f"{fits}/{len(runs)}" + (f" ({fits / len(runs):.0%})" if runs else "")
    contradicted = sum(bool(d.get("contradictions")) for d in delivered)
    over = sum(int(run.get("trained_over_device") or 0) for _, run in runs)
    trained = sum(int(run.get("trained") or 0) for _, run in runs)
    return (f"| {precision} | `{setting}` | {label} | {len({seed for seed, _ in runs})} | **{share}** "
            f"| {_kib_range([d['arena_bytes'] for d in measured])} "
            f"| {_kib_range([d['flash_bytes'] for d in measured])} | {over}/{trained} | {contradicted} |")


def fit_rows(record: dict[str, Any]) -> list[str]:
    """The fit table of a ``bench_fit`` record: per precision, constraints setting and threshold, then all thresholds;
    and every final model that does not fit, with its figures."""
    settings = record["settings"]
    lines = ["| precision | constraints | × | seeds | **finals that fit (measured)** | measured arena | `.tflite` "
             "| trained children predicted not to fit | finals contradicting their prediction |",
             "|---|---|---|---|---|---|---|---|---|"]
    misses = []
    for precision in settings["precisions"]:
        for setting in settings["constraints"]:
            for m in settings["multipliers"]:
                runs = _fit_runs(record, precision, setting, m)
                if runs:
                    lines.append(fit_row(precision, setting, f"{m:g}", runs))
            every = _fit_runs(record, precision, setting)
            if every:
                lines.append(fit_row(precision, setting, "all", every))
            for seed, run in every:
                d = _deliverable(run)
                if d.get("fits_device") is not True:
                    figures = ("not measured" if d.get("arena_bytes") is None else
                               f"arena {d['arena_bytes']:,} bytes, predicted {d['predicted_arena_bytes']:,}; "
                               f"`.tflite` {d['flash_bytes']:,} bytes, predicted {d['predicted_tflite_bytes']:,}")
                    misses.append(f"{precision} `{setting}` seed {seed} ×{run['multiplier']:g} "
                                  f"({run['best_mflops']:.1f} MFlops: {figures})")
    device = record["searches"][0]["device"] if record["searches"] else None
    limits = (f" on the {device['name']} ({device['sram_bytes']:,} bytes of SRAM, {device['flash_bytes']:,} of "
              "flash)") if device else ""
    return [*lines, "", f"Final models that do not fit{limits}: " + ("; ".join(misses) if misses else "none") + "."]


def fit_source(record: dict[str, Any], name: str) -> str:
    """The line under the fit table: which file, command, commit, machine and how much of the run finished."""
    settings = record["settings"]
    planned = settings["seeds"] * len(settings["precisions"]) * len(settings["constraints"])
    return _searches_source(record, name, f"{len(record['searches'])} of {planned} searches done")


def _load(results: Path, prefix: str) -> list[tuple[str, dict[str, Any]]]:
    return [(p.name, json.loads(p.read_text(encoding="utf-8"))) for p in sorted(results.glob(f"{prefix}-*.json"))]


def tables(results: Path) -> dict[str, str]:
    """Every table the results give, by marker name (a kind with no results file gives none)."""
    out: dict[str, str] = {}
    strategies, demos, tflm = _load(results, "strategies"), _load(results, "demo"), _load(results, "tflm")
    fit, pareto, cost = _load(results, "fit"), _load(results, "pareto"), _load(results, "cost")
    proxies, dataset, scale = _load(results, "proxies"), _load(results, "dataset"), _load(results, "scale")
    if strategies:
        name, record = strategies[-1]
        ran = record["settings"]["configs"]
        first = tuple(c for c in ran if c in FIRST_TABLE)
        halving = (DEFAULT_CONFIG, *(c for c in ran if c not in FIRST_TABLE))
        for table, configs in (("strategies", first), ("halving", halving)):
            out[table] = "\n".join([*strategy_rows(record, configs), "", strategy_source(record, name, configs)])
    if demos:
        name, record = demos[-1]
        source = f"From `benchmarks/results/{name}`, commit `{record['commit'][:7]}`."
        out["demo-runs"] = "\n".join([*demo_runs(record), "", source])
        out["demo-tflite"] = "\n".join([*demo_tflite(record), "", source])
        out["demo-times"] = "\n".join(demo_times(demos))
    if tflm:
        name, record = tflm[-1]
        out["tflite-size"] = "\n".join([*tflite_size_rows(record), "", tflite_size_source(record, name)])
    if fit:
        name, record = fit[-1]
        out["fit"] = "\n".join([*fit_rows(record), "", fit_source(record, name)])
    if pareto:
        name, record = pareto[-1]
        out["pareto"] = "\n".join([*pareto_rows(record), "", pareto_source(record, name, _searches_source)])
    if cost:
        out["cost"] = cost_table(cost[-1][1], cost[-1][0], _searches_source)
    if proxies:
        name, record = proxies[-1]
        out["proxies"] = "\n".join([*proxies_rows(record), "", proxies_source(record, name, _searches_source)])
    if dataset:
        out["dataset"] = dataset_table(dataset[-1][1], dataset[-1][0])
        out["dataset-runs"] = "\n".join(dataset_runs(dataset))
    out.update(scale_tables(scale))
    return out


def regenerate(doc: str, generated: dict[str, str]) -> tuple[str, list[str]]:
    """``doc`` with every marked table replaced by its generated text; the names of marked tables with no results."""
    missing: list[str] = []

    def replace(match: re.Match[str]) -> str:
        name = match["name"]
        if name not in generated:
            missing.append(name)
            return match[0]
        return f"{match[1]}{generated[name]}\n{match[4]}"

    return MARKER.sub(replace, doc), missing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--check", action="store_true", help="fail if the document differs from what the results give")
    parser.add_argument("--doc", type=Path, default=DEFAULT_DOC)
    parser.add_argument("--results", type=Path, default=DEFAULT_RESULTS)
    ns = parser.parse_args(argv)
    doc = ns.doc.read_text(encoding="utf-8")
    new, missing = regenerate(doc, tables(ns.results))
    if missing:
        print(f"no results for the tables {', '.join(missing)} in {ns.results}", file=sys.stderr)
        return 1
    if ns.check:
        if new != doc:
            print(f"{ns.doc} differs from what {ns.results} gives: run python -m benchmarks.tables", file=sys.stderr)
            return 1
        return 0
    if new != doc:
        ns.doc.write_text(new, encoding="utf-8")
        print(f"{ns.doc}: tables rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())
