"""The rows of ``affnas results``: a run's best candidate as Table I lists it, as JSON, csv or an aligned table."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from typing import Any

from affnas.client import Run, Search
from search_space.classes import ACCURACY_KEYS

CLASSES = ACCURACY_KEYS


RESULT_FIELDS = ("run", "multiplier", "flops_threshold", "run_status", "candidate", "genome", "hash", "flops",
                 "params", "predicted_latency_s", "peak_ram_bytes", "flash_bytes", "fits_device", "val_accuracy",
                 "final_status", "test_accuracy", "fp32_arena_bytes", "int8_arena_bytes", "int8_flash_bytes",
                 "int8_test_accuracy")
"""The keys of a ``results`` row (``--format json``); the ``*_accuracy`` ones are per-class objects. The arena and
int8 figures are the final model's as TensorFlow Lite Micro measured them (None without its TFLite files)."""
CSV_FIELDS = tuple(f"{name}_{c}" if name.endswith("_accuracy") else name
                   for name in RESULT_FIELDS for c in (CLASSES if name.endswith("_accuracy") else ("",)))
"""The csv columns: a row's keys with each accuracy spread over ``<split>_accuracy_<class>``."""
_BEST_FIELDS = ("flops", "params", "predicted_latency_s", "peak_ram_bytes", "flash_bytes", "fits_device")


def result_row(run: Run) -> dict[str, Any]:
    """A run's best candidate's Table I fields, and its final model's test accuracy (None where there is none)."""
    best = run["best"]
    final = run["final"]
    metrics = final["metrics"] if final and final["metrics"] else {}
    test = metrics.get("test_accuracy")
    int8_test = ((metrics.get("tflite") or {}).get("int8") or {}).get("test_accuracy")
    measured = final.get("measured") if final else None
    row: dict[str, Any] = dict.fromkeys(RESULT_FIELDS)
    row.update(run=run["id"], multiplier=run["multiplier"], flops_threshold=run["flops_threshold"],
               run_status=run["status"], final_status=final["status"] if final else None,
               test_accuracy={c: test.get(c) for c in CLASSES} if isinstance(test, dict) else None,
               int8_test_accuracy={c: int8_test.get(c) for c in CLASSES} if isinstance(int8_test, dict) else None)
    if measured:
        row.update(fp32_arena_bytes=measured["fp32"]["arena_bytes"], int8_arena_bytes=measured["int8"]["arena_bytes"],
                   int8_flash_bytes=measured["int8"]["flash_bytes"])
    if best is not None:
        row.update({name: best[name] for name in _BEST_FIELDS})  # type: ignore[literal-required]
        row.update(candidate=best["id"], genome=best["canonical"], hash=best["hash"],
                   val_accuracy=dict(best["val_accuracy"]) if best["val_accuracy"] else None)
    return row


def search_line(search: Search) -> str:
    """What the table's figures are judged by: ``search 3 on stm32f746g-disco: int8, constraints latency, sram,
    flash``."""
    return (f"search {search['id']} on {search['device']}: {search['precision']}, "
            f"constraints {', '.join(search['constraints'])}")


def result_rows(search: Search) -> list[dict[str, Any]]:
    return [result_row(run) for run in search["runs"]]


def flat(row: dict[str, Any]) -> dict[str, Any]:
    """``val_accuracy: {...}`` → ``val_accuracy_background``, … (in :data:`CSV_FIELDS`' order)."""
    out: dict[str, Any] = {}
    for name in RESULT_FIELDS:
        if name.endswith("_accuracy"):
            out.update({f"{name}_{c}": (row[name] or {}).get(c) for c in CLASSES})
        else:
            out[name] = row[name]
    return out


def as_csv(rows: list[dict[str, Any]]) -> str:
    """A header, then one line per run; an absent value is an empty field."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in flat(row).items()} for row in rows)
    return text.getvalue()


TABLE_COLUMNS: tuple[tuple[str, Callable[[dict[str, Any]], str]], ...] = (
    ("run", lambda r: str(r["run"])),
    ("mult", lambda r: f"{r['multiplier']:g}"),
    ("threshold MFlops", lambda r: f"{r['flops_threshold'] / 1e6:.2f}"),
    ("MFlops", lambda r: f"{r['flops'] / 1e6:.3f}"),
    ("params", lambda r: str(r["params"])),
    ("latency s", lambda r: f"{r['predicted_latency_s']:.3f}"),
    ("peak RAM KiB", lambda r: f"{r['peak_ram_bytes'] / 1024:.1f}"),
    ("flash KiB", lambda r: f"{r['flash_bytes'] / 1024:.1f}"),
    ("fits", lambda r: "yes" if r["fits_device"] else "no"),
    ("val bg/grasp/dont/mean", lambda r: _four(r["val_accuracy"])),
    ("test bg/grasp/dont/mean", lambda r: _four(r["test_accuracy"])),
    ("TFLM arena KiB fp32/int8", lambda r: _kib_pair(r["fp32_arena_bytes"], r["int8_arena_bytes"])),
    ("int8 test bg/grasp/dont/mean", lambda r: _four(r["int8_test_accuracy"])),
    ("genome", lambda r: str(r["genome"])),
)


def _kib_pair(fp32: int | None, int8: int | None) -> str:
    if fp32 is None or int8 is None:
        return "-"
    return f"{fp32 / 1024:.1f}/{int8 / 1024:.1f}"


def _four(acc: dict[str, float | None] | None) -> str:
    if not acc:
        return "-"
    return " ".join("-" if acc.get(k) is None else f"{acc[k]:.3f}" for k in CLASSES)


def as_table(rows: list[dict[str, Any]]) -> str:
    """Aligned columns: numbers to the right, the genome (last, the widest) to the left."""
    header = [name for name, _ in TABLE_COLUMNS]
    cells = []
    for row in rows:
        if row["candidate"] is None:
            cells.append([str(row["run"]), f"{row['multiplier']:g}", f"{row['flops_threshold'] / 1e6:.2f}",
                          *["-"] * (len(TABLE_COLUMNS) - 4), f"(no result: run {row['run_status']})"])
        else:
            cells.append([cell(row) for _, cell in TABLE_COLUMNS])
    widths = [max(len(line[i]) for line in [header, *cells]) for i in range(len(header))]
    last = len(header) - 1
    lines = ["  ".join(text.ljust(widths[i]) if i == last else text.rjust(widths[i]) for i, text in enumerate(line))
             for line in [header, *cells]]
    return "\n".join(line.rstrip() for line in lines) + "\n"
