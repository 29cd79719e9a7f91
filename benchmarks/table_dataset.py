"""BENCHMARKS.md's "dataset of the real size" table, from a ``benchmarks.bench_dataset`` record.

One row per step (registration, preprocessing at each input size, training), with its time and its
process's peak resident memory (``VmHWM``); then the first epoch's images/s against ``affnas bench-train``'s
(median and range of its rounds), and the goals judged: the training process's peak within 1.5 GiB, and its
memory not growing over an epoch (within each training epoch, from the raw samples: the last quarter's mean
VmRSS at most :data:`NOISE_KIB` above the first quarter's highest sample, with at least :data:`MIN_SAMPLES`
samples in each); the change between epochs (the validation pass) and over the whole span are shown too.
"""

from __future__ import annotations

import itertools
import statistics
from typing import Any

from benchmarks.bench_dataset import growth

GIB_KIB = 2**20
MIN_SAMPLES = 5
"""Samples each quarter of the training span needs before its growth is judged."""
NOISE_KIB = 1024
"""An epoch's growth judged as none: its last quarter's mean VmRSS at most this above its first quarter's highest
sample."""


def _mib(kib: float) -> str:
    return f"{kib / 1024:,.0f} MiB"


def _seconds(s: float) -> str:
    return f"{s:,.1f} s"


def _memory(step: dict[str, Any]) -> str:
    memory = step["memory"]
    return f"{_mib(memory['peak_kib'])} | {_mib(memory.get('peak_anon_sampled_kib', 0))}"


def _step_rows(record: dict[str, Any]) -> list[str]:
    ds = record["dataset"]
    lines = ["| step | what | time | peak RSS (VmHWM) | peak RssAnon (sampled) |", "|---|---|---|---|---|"]
    reg = record.get("registration")
    if reg:
        files = reg["snapshot"]["files"] if reg.get("snapshot") and "files" in reg["snapshot"] else None
        hashed = f", hashes {files:,} files" if files is not None else ""
        lines.append(f"| registration | `affnas dataset add` of {ds['frames']:,} frames (lists{hashed}, snapshot "
                     f"fingerprint) | {_seconds(reg['seconds'])} | {_memory(reg)} |")
    pre = record.get("preprocessing")
    if pre:
        earlier = False
        for size in pre["sizes"]:
            what = ("decodes every frame into the source pool, then resizes" if size["decoded"]
                    else "resizes the cached source pool")
            lines.append(f"| preprocessing {size['input_size']} px | {what}: {size['n_train']:,} train, "
                         f"{size['n_val']:,} val, {size['n_test']:,} test crops | {_seconds(size['seconds'])} "
                         f"| {'(same process) |' if earlier else _memory(pre)} |")
            earlier = True
    tr = record.get("training")
    if tr:
        settings = record["settings"]
        result = tr["result"]
        lines.append(f"| training | `affnas evaluate`, {len(tr['epochs'])} epoch(s) of {result['n_train']:,} "
                     f"crops, {settings['genome']['input_size']} px, {settings['threads']} thread(s); data ready in "
                     f"{_seconds(result['data_seconds'])} | {_seconds(tr['seconds'])} "
                     f"| {_memory(tr)} |")
    cold = record.get("training_cold")
    if cold:
        result = cold["result"]
        lines.append(f"| training, cold cache | `affnas evaluate`, 1 epoch in a fresh data directory: decodes the "
                     f"dataset in its own process first (data ready in {_seconds(result['data_seconds'])}) "
                     f"| {_seconds(cold['seconds'])} | {_memory(cold)} |")
    return lines


def _speed_line(record: dict[str, Any]) -> str | None:
    tr, bench = record.get("training"), record.get("bench_train") or []
    if not tr or not tr["epochs"] or not bench:
        return None
    first = tr["epochs"][0]

    def against(key: str, unit: str) -> str:
        rates = [b[key] for b in bench]
        median, mine = statistics.median(rates), first[key]
        return (f"**{mine:.0f} images/{unit}** against `affnas bench-train`'s {median:.0f} (median of {len(rates)}, "
                f"{min(rates):.0f}–{max(rates):.0f}): {mine / median:.0%} of the bare loop ({mine / max(rates):.0%}–"
                f"{mine / min(rates):.0%} over its range)")

    return (f"First epoch: {first['images']:,} images in {_seconds(first['seconds'])} "
            f"({_seconds(first['cpu_seconds'])} of CPU): {against('images_per_s', 's')}; per CPU second "
            f"{against('images_per_cpu_s', 'CPU s')}. "
            f"Same genome, batch {record['settings']['batch']}, {record['settings']['threads']} thread(s); the epoch "
            "counts its training batches only (the validation pass after it is not in it).")


def epoch_growth(training: dict[str, Any]) -> list[dict[str, Any]]:
    """:func:`benchmarks.bench_dataset.growth` within each training epoch, from the raw memory samples."""
    samples = training["memory"]["samples"]
    return [growth(samples, e["start_s"], e["end_s"]) for e in training["epochs"]]


def _flat(g: dict[str, Any]) -> bool | None:
    """Whether an epoch's memory did not grow; ``None``: too few samples to say."""
    if "vm_rss_growth_kib" not in g or min(g["samples_first"], g["samples_last"]) < MIN_SAMPLES:
        return None
    return bool(g["vm_rss_last_kib"] <= g["vm_rss_first_range_kib"][1] + NOISE_KIB)


def _growth_line(tr: dict[str, Any]) -> str:
    per_epoch = epoch_growth(tr)
    flats = [_flat(g) for g in per_epoch]
    verdict = ("missed" if False in flats else "met" if flats and None not in flats
               else f"not judged (an epoch has fewer than {MIN_SAMPLES} samples a quarter)")
    within = "; ".join(
        f"epoch {n}: {g['vm_rss_growth_kib'] / 1024:+,.1f} MiB ({_mib(g['vm_rss_first_kib'])} → "
        f"{_mib(g['vm_rss_last_kib'])}, {g['samples_first']} and {g['samples_last']} samples)"
        if "vm_rss_growth_kib" in g else f"epoch {n}: too short to sample" for n, g in enumerate(per_epoch, start=1))
    steps = [f"{(b['vm_rss_first_kib'] - a['vm_rss_last_kib']) / 1024:+,.1f} MiB after epoch {n}"
             for n, (a, b) in enumerate(itertools.pairwise(per_epoch), start=1)
             if "vm_rss_first_kib" in a and "vm_rss_first_kib" in b]
    between = f"; between epochs (the validation pass after one): {', '.join(steps)}" if steps else ""
    span = tr.get("span") or {}
    whole = (f". Over the whole training span, first quarter to last: {span['vm_rss_growth_kib'] / 1024:+,.1f} MiB "
             f"(RssAnon {span['rss_anon_growth_kib'] / 1024:+,.1f} MiB, RssFile "
             f"{span['rss_file_growth_kib'] / 1024:+,.1f} MiB)" if "vm_rss_growth_kib" in span else "")
    return (f"- Not growing over an epoch: **{verdict}** — VmRSS from the first quarter of each training epoch to "
            f"its last: {within}{between}{whole}.")


def _goal_lines(record: dict[str, Any]) -> list[str]:
    tr = record.get("training")
    if not tr or not tr.get("epochs") or not tr["memory"].get("samples"):
        return ["Goals not judged: no training memory series in this record."]
    goal = record["settings"]["goal_rss_kib"]
    peak = tr["memory"]["peak_kib"]
    lines = [f"- Resident memory within {goal / GIB_KIB:.1f} GiB: **{'met' if peak <= goal else 'missed'}** — the "
             f"training process peaked at {_mib(peak)} (VmHWM), "
             + (f"{_mib(goal - peak)} under." if peak <= goal else f"{_mib(peak - goal)} over."),
             _growth_line(tr)]
    for key, what in (("training_cold", "The first child on a cold cache (it decodes the dataset in the worker's "
                                         "process, then trains)"),
                      ("preprocessing", "The preprocessing process (what a worker does in its own process when it "
                                        "is the host's first to train the dataset)")):
        if key in record:
            memory = record[key]["memory"]
            within = "within" if memory["peak_kib"] <= goal else "over"
            lines.append(f"- {what} peaked at {_mib(memory['peak_kib'])} (VmHWM; RssAnon at most "
                         f"{_mib(memory.get('peak_anon_sampled_kib', 0))} in the samples, the rest is file pages: "
                         f"libraries and the memory-mapped pools): **{within}** {goal / GIB_KIB:.1f} GiB.")
    return lines


def dataset_rows(record: dict[str, Any]) -> list[str]:
    """The table, the speed line and the goals."""
    speed = _speed_line(record)
    return [*_step_rows(record), "", *([speed, ""] if speed else []), *_goal_lines(record)]


def dataset_source(record: dict[str, Any], name: str) -> str:
    """Which file, command, commit, machine and load the record is of, and the dataset it measured."""
    machine, ds = record["machine"], record["dataset"]
    gen = ds.get("generator") or {}
    size = f"{gen['width']} × {gen['height']}, " if gen else ""
    loads = [machine.get("load_average_at_start") or []]
    loads += [record[k]["load_average_after"] for k in ("registration", "preprocessing", "training")
              if k in record and "load_average_after" in record[k]]
    load = "; ".join(", ".join(f"{v:.1f}" for v in la) for la in loads)
    state = "finished" if record.get("finished") else "had not finished when the file was written"
    return (f"From `benchmarks/results/{name}` (`{' '.join(record['command'])}`): commit `{record['commit'][:7]}`"
            f"{' (with uncommitted changes)' if record.get('dirty') else ''}, {machine['cpus']} CPUs "
            f"({machine['platform']}, Python {machine['python']}), niceness {record['settings'].get('nice', 0)}; "
            f"dataset {ds['frames']:,} frames of {ds['instances']} instances ({size}{ds['disk_bytes'] / 2**30:.2f} GiB "
            f"on disk); load average (1, 5, 15 min) at the start and after each step: {load}; the run {state} after "
            f"{record.get('wall_s', 0):,.0f} s.")


def dataset_table(record: dict[str, Any], name: str) -> str:
    return "\n".join([*dataset_rows(record), "", dataset_source(record, name)])


def dataset_runs(records: list[tuple[str, dict[str, Any]]]) -> list[str]:
    """One line per record, oldest first: the commit measured and each process's peak memory and the main times."""
    lines = ["| record | commit | frames | genome's input | preprocessing: time, peak RSS / RssAnon | training: peak "
             "RSS / RssAnon; VmRSS growth within an epoch (most), over the span | first epoch, images/s (per CPU s) "
             "| cold-cache first child: peak RSS / RssAnon |", "|---|---|---|---|---|---|---|---|"]
    for name, record in records:
        pre, tr = record.get("preprocessing"), record.get("training")
        pre_cell = (f"{_seconds(sum(s['seconds'] for s in pre['sizes']))}, {_memory(pre).replace(' | ', ' / ')}"
                    if pre else "-")
        tr_cell, speed = "-", "-"
        if tr:
            span = tr.get("span") or {}
            within = [g["vm_rss_growth_kib"] for g in epoch_growth(tr) if "vm_rss_growth_kib" in g] \
                if tr["memory"].get("samples") else []
            most = f"{max(within) / 1024:+,.1f} MiB" if within else "-"
            grown = f"{span['vm_rss_growth_kib'] / 1024:+,.1f} MiB" if "vm_rss_growth_kib" in span else "-"
            tr_cell = f"{_memory(tr).replace(' | ', ' / ')}; {most}, {grown}"
            first = tr["epochs"][0] if tr["epochs"] else None
            speed = f"{first['images_per_s']:.0f} ({first['images_per_cpu_s']:.0f})" if first else "-"
        cold = _memory(record["training_cold"]).replace(" | ", " / ") if "training_cold" in record else "-"
        lines.append(f"| `{name}` | `{record['commit'][:7]}`{' (dirty)' if record.get('dirty') else ''} "
                     f"| {record['dataset']['frames']:,} | {record['settings']['genome']['input_size']} px "
                     f"| {pre_cell} | {tr_cell} | {speed} | {cold} |")
    return lines
