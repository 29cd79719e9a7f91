"""The rows of ``affnas results``: a run's best candidate as Table I lists it (a pareto search: a row per member of
its front), as JSON, csv or an aligned table; and ``affnas front``'s table."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from typing import Any

from affnas.client import Final, Front, Run, Search
from search_space.classes import ACCURACY_KEYS
from search_space.objectives import OBJECTIVES
from search_space.precisions import PRECISIONS

CLASSES = ACCURACY_KEYS


RESULT_FIELDS = ("run", "multiplier", "flops_threshold", "run_status", "candidate", "genome", "hash", "flops",
                 "params", "predicted_latency_s", "peak_ram_bytes", "flash_bytes", "fits_device", "val_accuracy",
                 "final_status", "test_accuracy", "precision", "delivered_fits_device", "delivered_arena_bytes",
                 "delivered_flash_bytes", "delivered_test_accuracy", "other_precision", "other_fits_device",
                 "other_arena_bytes", "other_flash_bytes", "other_test_accuracy", "contradictions", "rank_position")
"""The keys of a ``results`` row (``--format json``); the ``*_accuracy`` ones are per-class objects. ``fits_device``
is the best candidate's, on its predicted figures. ``delivered_*`` are of the final model's ``.tflite`` at the
search's ``precision`` (the file the team ships), ``other_*`` of the one at ``other_precision``, as TensorFlow Lite
Micro measured them (None without its TFLite files: a file not measured is not known to fit); ``contradictions``
says where the delivered file's measured figures contradict the prediction, both figures each (None: nowhere).
``rank_position`` is a front member's position in its run's selection order (None for a threshold search's run)."""
CSV_FIELDS = tuple(f"{name}_{c}" if name.endswith("_accuracy") else name
                   for name in RESULT_FIELDS for c in (CLASSES if name.endswith("_accuracy") else ("",)))
"""The csv columns: a row's keys with each accuracy spread over ``<split>_accuracy_<class>``."""
_BEST_FIELDS = ("flops", "params", "predicted_latency_s", "peak_ram_bytes", "flash_bytes", "fits_device")


def _per_class(acc: Any) -> dict[str, Any] | None:
    return {c: acc.get(c) for c in CLASSES} if isinstance(acc, dict) else None


def _file_fields(final: Final, precision: str, prefix: str) -> dict[str, Any]:
    """A final model's ``.tflite`` at ``precision`` as TFLM measured it, keyed ``<prefix>_fits_device`` and so on."""
    files: dict[str, Any] = dict(final.get("measured") or {})  # by precision
    measured = files.get(precision)
    fits = (final.get("fits_device") or {}).get(precision)
    tflite = (final["metrics"] or {}).get("tflite") or {}
    return {f"{prefix}_fits_device": fits if measured else None,
            f"{prefix}_arena_bytes": measured["arena_bytes"] if measured else None,
            f"{prefix}_flash_bytes": measured["flash_bytes"] if measured else None,
            f"{prefix}_test_accuracy": _per_class((tflite.get(precision) or {}).get("test_accuracy"))}


def result_row(run: Run, precision: str = PRECISIONS.default) -> dict[str, Any]:
    """A run's best candidate's Table I fields, and its final model's test accuracy and files (None where there are
    none), the file at the search's ``precision`` first."""
    best = run["best"]
    final = run["final"]
    metrics = final["metrics"] if final and final["metrics"] else {}
    other = next(p for p in PRECISIONS.names() if p != precision)
    row: dict[str, Any] = dict.fromkeys(RESULT_FIELDS)
    row.update(run=run["id"], multiplier=run["multiplier"], flops_threshold=run["flops_threshold"],
               run_status=run["status"], final_status=final["status"] if final else None,
               test_accuracy=_per_class(metrics.get("test_accuracy")), precision=precision, other_precision=other)
    if final:
        row.update(_file_fields(final, precision, "delivered"), **_file_fields(final, other, "other"))
        deliverable = final.get("deliverable")
        found = deliverable["contradictions"] if deliverable else []
        row.update(contradictions="; ".join(c["message"] for c in found) or None)
    if best is not None:
        row.update({name: best[name] for name in _BEST_FIELDS})  # type: ignore[literal-required]
        row.update(candidate=best["id"], genome=best["canonical"], hash=best["hash"],
                   val_accuracy=dict(best["val_accuracy"]) if best["val_accuracy"] else None)
    return row


def search_line(search: Search) -> str:
    """What the table's figures are judged by: ``search 3 on stm32f746g-disco: int8, constraints latency, sram,
    flash``."""
    return (f"search {search['id']} on {search['device']}: {search['precision']}, "
            f"constraints {', '.join(search['constraints'])}"
            + ("; SIMULATED results, not trained networks" if search.get("simulated") else ""))


def has_front(search: Search) -> bool:
    """Whether ``search``'s objective optimises a front (pareto), so its results are the front's members."""
    name = search.get("objective", OBJECTIVES.default)
    return name in OBJECTIVES and OBJECTIVES.get(name).multi_objective


def result_rows(search: Search, front: Front | None = None) -> list[dict[str, Any]]:
    """A row per run; with a pareto search's ``front``, a row per member of it (fastest first), each with the
    member's final model's figures where it has one."""
    precision = search.get("precision", PRECISIONS.default)
    if front is None:
        return [result_row(run, precision) for run in search["runs"]]
    [run] = search["runs"]
    rows = []
    for member in front["members"]:
        row = result_row(Run(**{**run, "best": member, "final": member["final"]}), precision)
        row["rank_position"] = member["rank_position"]
        rows.append(row)
    return rows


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
    ("val bg/grasp/dont/mean", lambda r: _four(r["val_accuracy"])),
    ("test bg/grasp/dont/mean", lambda r: _four(r["test_accuracy"])),
    ("delivered .tflite arena/file KiB", lambda r: _file(r, "delivered", "precision")),
    ("fits", lambda r: _fits(r["delivered_fits_device"])),
    ("delivered test bg/grasp/dont/mean", lambda r: _four(r["delivered_test_accuracy"])),
    ("other .tflite arena/file KiB", lambda r: _file(r, "other", "other_precision")),
    ("fits", lambda r: _fits(r["other_fits_device"])),
    ("genome", lambda r: str(r["genome"])),
)
"""The table's columns: the figures of the best candidate, then the final model's delivered file (the search's
precision) and the other one, their fit as TFLM measured them (``?``: not measured), then the genome."""


def _file(row: dict[str, Any], prefix: str, precision_key: str) -> str:
    arena, flash = row[f"{prefix}_arena_bytes"], row[f"{prefix}_flash_bytes"]
    if arena is None or flash is None:
        return f"{row[precision_key]} -"
    return f"{row[precision_key]} {arena / 1024:.1f}/{flash / 1024:.1f}"


def _fits(fits: bool | None) -> str:
    return "?" if fits is None else "yes" if fits else "no"


def _four(acc: dict[str, float | None] | None) -> str:
    if not acc:
        return "-"
    return " ".join("-" if acc.get(k) is None else f"{acc[k]:.3f}" for k in CLASSES)


FRONT_COLUMNS = (("rank", lambda r: str(r["rank_position"])), ("final", lambda r: str(r["final_status"] or "-")))
"""A front member's row leads with its rank in the run's selection order and its final training's status."""


def as_table(rows: list[dict[str, Any]]) -> str:
    """Aligned columns: numbers to the right, the genome (last, the widest) to the left; a front's rows lead with
    each member's rank and final training."""
    front = any(row["rank_position"] is not None for row in rows)
    columns = (*FRONT_COLUMNS, *TABLE_COLUMNS) if front else TABLE_COLUMNS
    header = [name for name, _ in columns]
    cells = []
    for row in rows:
        if row["candidate"] is None:
            cells.append([str(row["run"]), f"{row['multiplier']:g}", f"{row['flops_threshold'] / 1e6:.2f}",
                          *["-"] * (len(columns) - 4), f"(no result: run {row['run_status']})"])
        else:
            cells.append([cell(row) for _, cell in columns])
    widths = [max(len(line[i]) for line in [header, *cells]) for i in range(len(header))]
    last = len(header) - 1
    lines = ["  ".join(text.ljust(widths[i]) if i == last else text.rjust(widths[i]) for i, text in enumerate(line))
             for line in [header, *cells]]
    notes = [f"{_who(row)}: the measured figures contradict the prediction: {row['contradictions']}"
             for row in rows if row["contradictions"]]
    return "\n".join([*(line.rstrip() for line in lines), *notes]) + "\n"


def _who(row: dict[str, Any]) -> str:
    return f"run {row['run']}" if row["rank_position"] is None else f"candidate {row['candidate']}"


def front_table(front: Front) -> str:
    """``affnas front``: a line per member of the front (fastest first), then the hypervolume by generation."""
    header = ["rank", "candidate", "error", "latency s", "arena KiB", "final", "genome"]
    cells = [[str(m["rank_position"]), str(m["id"]), "-" if m["penalty"] is None else f"{m['penalty']:.4f}",
              f"{m['predicted_latency_s']:.3f}",
              "-" if m["predicted_arena_bytes"] is None else f"{m['predicted_arena_bytes'] / 1024:.1f}",
              m["final"]["status"] if m["final"] else "-", m["canonical"]] for m in front["members"]]
    widths = [max(len(line[i]) for line in [header, *cells]) for i in range(len(header))]
    last = len(header) - 1
    lines = ["  ".join(t.ljust(widths[i]) if i == last else t.rjust(widths[i]) for i, t in enumerate(line)).rstrip()
             for line in [header, *cells]]
    ref = front["reference_point"]
    lines.append(f"hypervolume (reference: error {ref['validation_error']:g}, latency "
                 f"{ref['predicted_latency_s']:.3f} s, arena {ref['predicted_arena_bytes'] / 1024:.1f} KiB): "
                 + (", ".join(f"generation {h['generation']} {h['hypervolume']:.4f}" for h in front["hypervolume"])
                    or "none yet"))
    return "\n".join(lines) + "\n"
