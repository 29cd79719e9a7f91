"""What `affnas demo` ends with: its summary table per threshold, the final models as TensorFlow Lite Micro ran
them, and the search's HTML report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx

from affnas.errors import CommandError
from search_space.classes import ACCURACY_KEYS
from search_space.precisions import PRECISIONS


def _fmt_acc(acc: dict[str, float] | None) -> str:
    if not acc:
        return "-"
    return " / ".join(f"{acc[k]:.3f}" for k in ACCURACY_KEYS)


def _fits(final: dict[str, Any]) -> str:
    """Whether the final model's delivered file fits, on the measured figures only."""
    fits = (final.get("deliverable") or {}).get("fits_device")
    return "unknown: not measured" if fits is None else "yes" if fits else "no"


def report(client: httpx.Client, search: dict[str, Any], data_dir: Path) -> str:
    lines = [f"# affnas demo: search {search['id']} ({search['status']})", "",
             f"Deployment: {search['precision']}; a child is trained only within {', '.join(search['constraints'])}",
             ""]
    if search.get("status_reason"):
        lines += [f"Reason: {search['status_reason']}", ""]
    lines += [
        "| multiplier | threshold MFlops | best genome | MFlops | predicted latency s | peak RAM KiB | flash KiB "
        f"| fits STM32F746 ({search.get('precision', PRECISIONS.default)} file, measured) "
        "| val acc bg / grasp / dont / mean | test acc bg / grasp / dont / mean |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in search["runs"]:
        best = run.get("best")
        final = run.get("final") or {}
        metrics = final.get("metrics") or {}
        test_acc = metrics.get("test_accuracy") if isinstance(metrics, dict) else None
        if best is None:
            lines.append(f"| {run['multiplier']} | {run['flops_threshold'] / 1e6:.2f} | (none: {run['status']}) "
                         "| | | | | | | |")
            continue
        lines.append(
            f"| {run['multiplier']} | {run['flops_threshold'] / 1e6:.2f} | `{best['canonical']}` "
            f"| {best['flops'] / 1e6:.3f} | {best['predicted_latency_s']:.3f} | {best['peak_ram_bytes'] / 1024:.1f} "
            f"| {best['flash_bytes'] / 1024:.1f} | {_fits(final)} "
            f"| {_fmt_acc(best.get('val_accuracy'))} | {_fmt_acc(test_acc)} |"
        )
    lines += ["", *device_table(search), ""]
    for run in search["runs"]:
        artifacts = (run.get("final") or {}).get("artifacts") or {}
        if artifacts:
            lines.append(f"- run {run['id']} (x{run['multiplier']}): " + ", ".join(
                f"[{name}]({url})" for name, url in sorted(artifacts.items()) if url))
    lines.append("")
    return "\n".join(lines)


def device_table(search: dict[str, Any]) -> list[str]:
    """The final models as TensorFlow Lite Micro runs them: the delivered file (the search's precision) first, then
    the other; arena and file, measured and predicted, fit on the measured figures, and test accuracy."""
    precision = search.get("precision", PRECISIONS.default)
    order = [precision, *(p for p in PRECISIONS.names() if p != precision)]
    lines = [
        f"On the microcontroller (TensorFlow Lite Micro on this host, every test crop; the {precision} file is the "
        "one delivered):", "",
        "| multiplier | precision | TFLM arena KiB | predicted arena KiB | .tflite KiB | fits (measured) "
        "| test acc bg / grasp / dont / mean |",
        "|---|---|---|---|---|---|---|",
    ]
    notes = []
    for run in search["runs"]:
        final = run.get("final") or {}
        if not final.get("measured"):
            reason = final.get("tflite_error") or final.get("tflite_status") or final.get("status") or "no final model"
            lines.append(f"| {run['multiplier']} | {precision} (delivered) | - | - | - | unknown: not measured "
                         f"| (no TFLite files: {reason}) |")
            continue
        tflite = (final.get("metrics") or {}).get("tflite") or {}
        predicted = final.get("predicted") or {}
        deliverable = final.get("deliverable") or {}
        for p in order:
            measured = final["measured"][p]
            predicted_arena = (deliverable.get("predicted_arena_bytes") if p == precision else None) or predicted.get(
                f"{p}_arena_bytes") or 0
            lines.append(
                f"| {run['multiplier']} | {p}{' (delivered)' if p == precision else ''} "
                f"| {measured['arena_bytes'] / 1024:.1f} | {predicted_arena / 1024:.1f} "
                f"| {measured['flash_bytes'] / 1024:.1f} | {'yes' if final['fits_device'][p] else 'no'} "
                f"| {_fmt_acc((tflite.get(p) or {}).get('test_accuracy'))} |")
        notes += [f"- x{run['multiplier']}: the measured figures contradict the prediction: {c['message']}"
                  for c in deliverable.get("contradictions") or []]
    return [*lines, *(["", *notes] if notes else [])]


def write_html_report(client: httpx.Client, search_id: int, data_dir: Path) -> Path:
    """The search's self-contained HTML report, as ``affnas report`` writes it."""
    response = client.get(f"/searches/{search_id}/report.html")
    if response.status_code != 200:
        raise CommandError(f"the API did not give the report: {response.status_code} {response.text[:500]}")
    path = data_dir / f"demo-report-search-{search_id}.html"
    tmp = path.with_suffix(".html.tmp")
    tmp.write_bytes(response.content)
    tmp.replace(path)
    return path
