"""TFLite export and TensorFlow Lite Micro measurement of random genomes, against the cost counters.

    .venv/bin/python benchmarks/bench_tflm.py [--genomes 300] [--seed 0] [--out raw.jsonl] [--results [PATH]]

For each of ``--genomes`` genomes drawn by ``search_space.space.random_genome`` from the
default space (each field uniform in its range, two stride-2 blocks forced): a random-weight
PyTorch model (default init; BN affine drawn at random, BN statistics set to the real batch
statistics of random inputs so that activations stay in a trained network's range), exported
by ``worker.tflite.export_tflite`` to fp32 and full-int8 (calibrated on ``--representative``
random images in [-1, 1]; fp32 checked in LiteRT on ``--check`` images), then each flatbuffer
run in the TFLM host interpreter (``worker.tflite.run_tflm``) on the check images, reading
the arena TFLM allocated (``print_allocations``: total = head + tail).

It reports, as ratios measured / predicted (median, worst = furthest from 1, share within 1%):
the contract's ``peak_ram_bytes`` and ``search_space.arena.predicted_arena_bytes`` (and its head
and tail) against the arena, ``flash_bytes`` against the fp32 ``.tflite`` size and ``params``
(= flash_bytes / 4) against the int8 size, and ``search_space.tflite_size.predicted_tflite_bytes``
against both files (and its mean and worst absolute relative error, ``tflite_size``); fp32 TFLite vs
PyTorch (evaluated in float64) max abs diff; int8 vs fp32 argmax agreement per pixel; host seconds
per export and per invoke; every genome that failed, with its error. ``--fit`` also prints the
least-squares fits of the persistent op data that ``search_space.arena.TAIL_FIT`` holds and of the
flatbuffer overhead that ``search_space.tflite_size.OVERHEAD_FIT`` holds. It prints what it measured
and how, then one JSON line; ``--results`` also writes the summary and every genome's figures to
``benchmarks/results/tflm-<UTC>.json`` (or PATH), from which ``python -m benchmarks.tables``
makes BENCHMARKS.md's file-size table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import sys
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

import numpy as np
import torch

from benchmarks.records import RESULTS, provenance, write_results
from search_space.arena import (
    CHANNEL_OP_DATA_BYTES,
    EVAL_TENSOR_BYTES,
    NODE_BYTES,
    ArenaPrecision,
    predicted_arena_bytes,
    predicted_arena_head_bytes,
    predicted_arena_tail_bytes,
    tflite_ops,
)
from search_space.cost import genome_cost
from search_space.genome import Genome
from search_space.resolve import resolve
from search_space.space import DEFAULT_SPACE, random_genome
from search_space.tflite_size import counted_tflite_bytes, overhead_features, predicted_tflite_bytes, tflite_graph
from testkit.networks import randomized_model
from worker.tflite import export_tflite, run_tflm
from worker.tflite.convert import reference_logits


def ratio_summary(ratios: list[float]) -> dict[str, Any]:
    if not ratios:
        return {"n": 0}
    worst = max(ratios, key=lambda r: abs(r - 1))
    return {
        "n": len(ratios),
        "median": statistics.median(ratios),
        "min": min(ratios),
        "max": max(ratios),
        "worst": worst,
        "within_1pct": sum(abs(r - 1) <= 0.01 for r in ratios) / len(ratios),
    }


PRECISIONS: tuple[ArenaPrecision, ...] = ("fp32", "int8")
SIZE_GOAL = 0.02
"""The file-size predictor's goal: within 2 % of the real file."""


def error_summary(pairs: list[tuple[str, int, int]]) -> dict[str, Any]:
    """(genome, measured, predicted) → mean and worst absolute relative error of the prediction, and where."""
    if not pairs:
        return {"n": 0}
    errors = [(abs(p - m) / m, g, m, p) for g, m, p in pairs]
    worst = max(errors)
    return {
        "n": len(errors),
        "mean_abs_rel_error": statistics.mean(e for e, *_ in errors),
        "worst_abs_rel_error": worst[0],
        "worst": {"genome": worst[1], "measured": worst[2], "predicted": worst[3]},
        "within_goal": sum(e <= SIZE_GOAL for e, *_ in errors) / len(errors),
    }


def tail_features(genome: Genome) -> dict[str, int]:
    """What search_space.arena's tail model counts in the converted graph."""
    net = resolve(genome)
    ops = tflite_ops(net)
    convs = sum(1 for op in ops if op.channels)
    return {
        "tensors": 1 + len(ops) + 2 * convs + sum(1 for op in ops if op.kind in ("MEAN", "RESIZE_BILINEAR")),
        "ops": len(ops),
        "channels": sum(op.channels for op in ops),
        "blocks": len(net.blocks),
        "hard_swish": sum(1 for op in ops if op.kind == "HARD_SWISH"),
        "residual": sum(1 for b in net.blocks if b.residual),
    }


def measure(genome: Genome, seed: int, n_check: int, n_repr: int) -> dict[str, Any]:
    size = genome.input_size
    rng = np.random.default_rng(seed)
    check = rng.uniform(-1, 1, (n_check, 3, size, size)).astype(np.float32)
    representative = rng.uniform(-1, 1, (n_repr, 3, size, size)).astype(np.float32)
    model = randomized_model(genome, seed)
    start = time.perf_counter()
    models = export_tflite(model, genome, check, representative)
    export_s = time.perf_counter() - start
    record: dict[str, Any] = {"export_s": export_s, "fp32_max_abs_diff": models.fp32_max_abs_diff}
    logits = {}
    start = time.perf_counter()
    for precision, data in (("fp32", models.fp32), ("int8", models.int8)):
        run = run_tflm(data, check)
        logits[precision] = run.logits
        record[precision] = {
            "arena": run.arena_bytes,
            "head": run.arena_head_bytes,
            "tail": run.arena_tail_bytes,
            "tflite_bytes": run.flash_bytes,
            "invoke_s": run.seconds_per_invoke,
            "allocations": run.allocations,
        }
    record["tflm_s"] = time.perf_counter() - start
    exact = reference_logits(model, check)
    with torch.inference_mode():
        torch32 = model(torch.from_numpy(check)).numpy()
    record["tflm_fp32_max_abs_diff"] = float(np.max(np.abs(logits["fp32"] - exact)))
    record["torch_fp32_max_abs_diff"] = float(np.max(np.abs(torch32 - exact)))
    record["logits_absmax"] = float(np.max(np.abs(exact)))
    record["int8_argmax_agreement"] = float(np.mean(logits["int8"].argmax(1) == logits["fp32"].argmax(1)))
    return record


def predictions(genome: Genome) -> dict[str, Any]:
    cost = genome_cost(genome)
    net = resolve(genome)
    out: dict[str, Any] = {"peak_ram_bytes": cost.peak_ram_bytes, "flash_bytes": cost.flash_bytes,
                           "params": cost.params, "flops": cost.flops}
    for p in PRECISIONS:
        out[p] = {
            "arena": predicted_arena_bytes(net, p),
            "head": predicted_arena_head_bytes(net, p),
            "tail": predicted_arena_tail_bytes(net, p),
            "tflite_bytes": predicted_tflite_bytes(net, p),
        }
    return out


def size_features(genome: Genome) -> dict[str, Any]:
    """What search_space.tflite_size counts exactly per precision, and the features its overhead fit multiplies."""
    graph = tflite_graph(resolve(genome))
    return {"counted": {p: counted_tflite_bytes(graph, p) for p in PRECISIONS},
            "overhead": list(overhead_features(graph))}


def fit_overhead(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Least squares of search_space.tflite_size.OVERHEAD_FIT: the file less what the predictor counts exactly."""
    out: dict[str, Any] = {}
    for p in PRECISIONS:
        rows = np.array([r["size_features"]["overhead"] for r in records], dtype=float)
        target = np.array([r["measured"][p]["tflite_bytes"] - r["size_features"]["counted"][p] for r in records],
                          dtype=float)
        coef, *_ = np.linalg.lstsq(rows, target, rcond=None)
        resid = target - rows @ coef
        sizes = np.array([r["measured"][p]["tflite_bytes"] for r in records], dtype=float)
        out[p] = {"a": float(coef[0]), "per_op": float(coef[1]), "per_data_tensor": float(coef[2]),
                  "per_op_kind": float(coef[3]), "max_abs_residual_bytes": float(np.max(np.abs(resid))),
                  "max_abs_residual_share": float(np.max(np.abs(resid) / sizes))}
    return out


def results_record(start: dict[str, Any], args: argparse.Namespace, summary: dict[str, Any],
                   records: list[dict[str, Any]]) -> dict[str, Any]:
    """The raw results of this run: its provenance (:mod:`benchmarks.records`), the summary, every genome's figures."""
    figures = ("tflite_bytes", "arena", "head", "tail")
    genomes = []
    for r in records:
        m, p = r["measured"], r["predicted"]
        genome: dict[str, Any] = {"i": r["i"], "genome": r["genome"], "flops": p["flops"], "params": p["params"],
                                  "flash_bytes": p["flash_bytes"], "peak_ram_bytes": p["peak_ram_bytes"]}
        for prec in PRECISIONS:
            genome[prec] = {"measured": {k: m[prec][k] for k in figures},
                            "predicted": {k: p[prec][k] for k in figures}}
        genomes.append(genome)
    return {
        **start,
        "settings": {"genomes": args.genomes, "seed": args.seed, "check": args.check,
                     "representative": args.representative, "reused": str(args.reuse) if args.reuse else None},
        "summary": summary,
        "genomes": genomes,
    }


def fit_tail(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Least squares of search_space.arena.TAIL_FIT: the tail less the structs and per-channel data it counts."""
    out = {}
    for p in ("fp32", "int8"):
        rows, target = [], []
        for r in records:
            f = r["features"]
            rows.append([1.0, f["blocks"], f["hard_swish"], f["residual"]])
            target.append(r["measured"][p]["tail"] - EVAL_TENSOR_BYTES * f["tensors"] - NODE_BYTES * f["ops"]
                          - CHANNEL_OP_DATA_BYTES * f["channels"])
        coef, *_ = np.linalg.lstsq(np.array(rows), np.array(target, dtype=float), rcond=None)
        resid = np.array(target) - np.array(rows) @ coef
        out[p] = {"a": float(coef[0]), "per_block": float(coef[1]), "per_hard_swish": float(coef[2]),
                  "per_residual": float(coef[3]), "max_abs_residual_bytes": float(np.max(np.abs(resid)))}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--genomes", type=int, default=300, help="random genomes (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--check", type=int, default=2, help="check images per genome (default %(default)s)")
    parser.add_argument("--representative", type=int, default=8, help="int8 calibration images (default %(default)s)")
    parser.add_argument("--out", type=Path, help="also write one JSON line per genome here")
    parser.add_argument("--fit", action="store_true", help="print the least-squares fit of the persistent tail")
    parser.add_argument("--from", dest="reuse", type=Path,
                        help="measure nothing: summarise the records of an earlier --out file with today's predictor")
    parser.add_argument("--genome", action="append", default=[], metavar="CANONICAL",
                        help="measure this genome (repeatable) instead of --genomes random ones")
    parser.add_argument("--results", nargs="?", type=Path, const=True, default=None, metavar="PATH",
                        help="also write the raw results as JSON (default path: benchmarks/results/tflm-<UTC>.json)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    start = provenance("tflm", ["python", "benchmarks/bench_tflm.py"])
    loads = start["machine"]["load_average_at_start"]
    load = loads[0] if loads else None
    print("TFLite export + TFLM host-interpreter arena, random genomes of the default space")
    print(f"  machine: {platform.platform()}, {os.cpu_count()} CPUs, python {platform.python_version()}, "
          f"1-minute load at start {load}")
    try:
        chosen = [Genome.from_canonical(c) for c in args.genome]
    except ValueError as exc:
        print(f"--genome: {exc}", file=sys.stderr)
        return 2
    if chosen:
        args.genomes = len(chosen)
    drawn = "the --genome genomes" if chosen else f"random_genome(random.Random({args.seed}))"
    print(f"  {args.genomes} genomes from {drawn}; random weights, BN stats of "
          f"random inputs; {args.check} check images, {args.representative} calibration images per genome")
    print("  arena = TFLM RecordingMicroAllocator's 'Arena allocation total' after the first invoke (head + tail); "
          "ratios are measured / predicted")
    rng = random.Random(args.seed)
    records: list[dict[str, Any]] = []
    failures: list[dict[str, Any]] = []
    out = args.out.open("w") if args.out else None
    started = time.perf_counter()
    if args.reuse:
        print(f"  (not measured now: the records of {args.reuse}, predictions recomputed)")
        for line in args.reuse.read_text().splitlines():
            old = json.loads(line)
            genome = Genome.from_canonical(old["genome"])
            old["predicted"], old["features"] = predictions(genome), tail_features(genome)
            old["size_features"] = size_features(genome)
            (records if "measured" in old else failures).append(old)
    for i in range(0 if args.reuse else args.genomes):
        genome = chosen[i] if chosen else random_genome(rng, DEFAULT_SPACE)
        record: dict[str, Any] = {"i": i, "genome": genome.canonical(), "predicted": predictions(genome),
                                  "features": tail_features(genome), "size_features": size_features(genome)}
        try:
            record["measured"] = measure(genome, args.seed * 100_003 + i, args.check, args.representative)
        except Exception as exc:  # every failure is reported, none hidden
            record["error"] = f"{type(exc).__name__}: {exc}"[:2000]
            record["traceback"] = traceback.format_exc()[-4000:]
            failures.append(record)
            print(f"  [{i + 1}/{args.genomes}] FAILED {genome.canonical()}: {record['error'][:300]}", flush=True)
        else:
            records.append(record)
            m, p = record["measured"], record["predicted"]
            print(f"  [{i + 1}/{args.genomes}] {p['flops'] / 1e6:7.1f} MFlops  fp32 arena {m['fp32']['arena']:>9,} "
                  f"(pred {p['fp32']['arena'] / m['fp32']['arena']:.3f}x, peak_ram {p['peak_ram_bytes']:>9,})  "
                  f"int8 arena {m['int8']['arena']:>8,} (pred {p['int8']['arena'] / m['int8']['arena']:.3f}x)  "
                  f".tflite pred {p['fp32']['tflite_bytes'] / m['fp32']['tflite_bytes']:.4f}x fp32, "
                  f"{p['int8']['tflite_bytes'] / m['int8']['tflite_bytes']:.4f}x int8  "
                  f"export {m['export_s']:5.1f} s", flush=True)
        if out:
            out.write(json.dumps(record) + "\n")
            out.flush()
    wall = time.perf_counter() - started
    if out:
        out.close()

    def ratios(fn: Any) -> list[float]:
        return [fn(r["measured"], r["predicted"]) for r in records]

    summary: dict[str, Any] = {
        "fp32_arena_vs_peak_ram_bytes": ratio_summary(ratios(lambda m, p: m["fp32"]["arena"] / p["peak_ram_bytes"])),
        "fp32_head_vs_peak_ram_bytes": ratio_summary(ratios(lambda m, p: m["fp32"]["head"] / p["peak_ram_bytes"])),
        "int8_arena_vs_peak_ram_bytes_over_4": ratio_summary(
            ratios(lambda m, p: m["int8"]["arena"] / (p["peak_ram_bytes"] / 4))),
    }
    for prec in ("fp32", "int8"):
        for part in ("arena", "head", "tail"):
            summary[f"{prec}_{part}_vs_predicted_{part}"] = ratio_summary(
                ratios(lambda m, p, prec=prec, part=part: m[prec][part] / p[prec][part]))
    summary["fp32_tflite_vs_flash_bytes"] = ratio_summary(
        ratios(lambda m, p: m["fp32"]["tflite_bytes"] / p["flash_bytes"]))
    summary["int8_tflite_vs_params"] = ratio_summary(ratios(lambda m, p: m["int8"]["tflite_bytes"] / p["params"]))
    for prec in PRECISIONS:
        summary[f"{prec}_tflite_vs_predicted_tflite_bytes"] = ratio_summary(
            ratios(lambda m, p, prec=prec: m[prec]["tflite_bytes"] / p[prec]["tflite_bytes"]))
    summary["tflite_size"] = {prec: error_summary(
        [(r["genome"], r["measured"][prec]["tflite_bytes"], r["predicted"][prec]["tflite_bytes"]) for r in records])
        for prec in PRECISIONS}
    summary["int8_tflite_minus_params_bytes_median"] = (
        statistics.median(r["measured"]["int8"]["tflite_bytes"] - r["predicted"]["params"] for r in records)
        if records else None)
    summary["tail_bytes"] = {p: {"median": statistics.median(r["measured"][p]["tail"] for r in records),
                                 "max": max(r["measured"][p]["tail"] for r in records)} for p in ("fp32", "int8")
                             } if records else None
    diffs = [r["measured"]["fp32_max_abs_diff"] for r in records]
    tflm_diffs = [r["measured"]["tflm_fp32_max_abs_diff"] for r in records]
    agreement = [r["measured"]["int8_argmax_agreement"] for r in records]
    summary["fp32_litert_max_abs_diff_max"] = max(diffs) if diffs else None
    summary["torch_fp32_vs_float64_max_abs_diff_max"] = (
        max(r["measured"]["torch_fp32_max_abs_diff"] for r in records) if records else None)
    summary["fp32_tflm_max_abs_diff_max"] = max(tflm_diffs) if tflm_diffs else None
    summary["int8_argmax_agreement"] = ({"median": statistics.median(agreement), "min": min(agreement)}
                                        if agreement else None)
    summary["seconds"] = ({
        "export_median": statistics.median(r["measured"]["export_s"] for r in records),
        "export_max": max(r["measured"]["export_s"] for r in records),
        "tflm_two_runs_median": statistics.median(r["measured"]["tflm_s"] for r in records),
        "fp32_invoke_median": statistics.median(r["measured"]["fp32"]["invoke_s"] for r in records),
        "int8_invoke_median": statistics.median(r["measured"]["int8"]["invoke_s"] for r in records),
        "wall_total": wall,
    } if records else {"wall_total": wall})
    summary["failures"] = [{"genome": f["genome"], "error": f["error"]} for f in failures]

    print(f"\n{len(records)} measured, {len(failures)} failed, {wall:.0f} s")
    print("  ratio measured / predicted                 n   median     min     max   worst  within 1%")
    for key, s in summary.items():
        if isinstance(s, dict) and "median" in s and "within_1pct" in s:
            print(f"  {key:40s} {s['n']:>4} {s['median']:8.3f} {s['min']:7.3f} {s['max']:7.3f} {s['worst']:7.3f} "
                  f"{s['within_1pct']:9.1%}")
    if records:
        print(f"  int8 .tflite - params: median {summary['int8_tflite_minus_params_bytes_median']:,.0f} bytes; "
              f"tail bytes fp32 median {summary['tail_bytes']['fp32']['median']:,} max "
              f"{summary['tail_bytes']['fp32']['max']:,}, int8 median {summary['tail_bytes']['int8']['median']:,} "
              f"max {summary['tail_bytes']['int8']['max']:,}")
        print(f"  fp32 vs PyTorch (float64) max abs diff: LiteRT {summary['fp32_litert_max_abs_diff_max']:.3g}, "
              f"TFLM {summary['fp32_tflm_max_abs_diff_max']:.3g} (PyTorch float32 itself: "
              f"{summary['torch_fp32_vs_float64_max_abs_diff_max']:.3g}); int8 vs fp32 argmax agreement median "
              f"{summary['int8_argmax_agreement']['median']:.3f}, min {summary['int8_argmax_agreement']['min']:.3f}")
        s = summary["seconds"]
        print(f"  seconds: export (fp32 + int8 + LiteRT check) median {s['export_median']:.1f}, "
              f"max {s['export_max']:.1f}; TFLM fp32 + int8 runs median {s['tflm_two_runs_median']:.2f}; "
              f"invoke fp32 {s['fp32_invoke_median']:.4f}, int8 {s['int8_invoke_median']:.4f}")
        for prec in PRECISIONS:
            e = summary["tflite_size"][prec]
            print(f"  {prec} .tflite size vs predicted_tflite_bytes: mean |error| {e['mean_abs_rel_error']:.3%}, "
                  f"worst {e['worst_abs_rel_error']:.3%} ({e['worst']['measured']:,} bytes measured, "
                  f"{e['worst']['predicted']:,} predicted, {e['worst']['genome']}); within {SIZE_GOAL:.0%}: "
                  f"{e['within_goal']:.1%}")
    for f in failures:
        print(f"  FAILED {f['genome']}: {f['error'][:500]}")
    if args.fit and records:
        summary["tail_fit"] = fit_tail(records)
        print("  tail fit (rest = a + b x blocks + c x HARD_SWISH + d x residual ADDs): "
              + json.dumps(summary["tail_fit"]))
        summary["overhead_fit"] = fit_overhead(records)
        print("  .tflite overhead fit (file - counted = a + b x ops + c x data tensors + d x op kinds): "
              + json.dumps(summary["overhead_fit"]))
    if args.results:
        path = RESULTS / f"tflm-{datetime.now(UTC):%Y%m%d-%H%M}.json" if args.results is True else args.results
        path.parent.mkdir(parents=True, exist_ok=True)
        write_results(path, results_record(start, args, summary, records))
        print(f"  raw results: {path}")
    print(json.dumps({"benchmark": "tflm", "args": {k: str(v) for k, v in vars(args).items()}, "summary": summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
