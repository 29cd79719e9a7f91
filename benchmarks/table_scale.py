"""BENCHMARKS.md's scale tables, from ``benchmarks.bench_scale`` records (``scale-*.json``).

Each measurement may come from a different run (a record holds what its ``--only`` selected), so
every table is made from the records that hold its measurement: one row per record and setting, the
newest last, each row naming its file, so a figure measured before a fix stays beside the one after.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from core.states import CandidateStatus

Records = list[tuple[str, dict[str, Any]]]
GOAL_UTILISATION = 0.90
GOAL_PASS_MS = 1000.0
GOAL_GET_P95_MS = 100.0
ROUTES = {
    "page_first_big": "candidates page, big search, offset 0",
    "page_deep_big": "candidates page, big search, deep offset",
    "page_first_typical": "candidates page, typical search, offset 0",
    "search_big": "the search, big",
    "search_typical": "the search, typical",
    "columns_big": "scatter data (`/columns`), big search",
    "columns_typical": "scatter data (`/columns`), typical search",
}


def _load(record: dict[str, Any]) -> str:
    start = record["machine"].get("load_average_at_start") or []
    return f"{start[0]:.1f}" if start else "?"


def _after(result: dict[str, Any]) -> str:
    return f"{result['load_average_after'][0]:.1f}" if result.get("load_average_after") else "?"


def _with(records: Records, prefix: str) -> list[tuple[str, dict[str, Any], str, dict[str, Any]]]:
    return [(name, record, key, result) for name, record in records
            for key, result in record["results"].items() if key.split("/")[0] == prefix]


def _file(name: str, record: dict[str, Any]) -> str:
    return f"`{name}` (`{record['commit'][:7]}`{', dirty' if record.get('dirty') else ''})"


def _mib(kib: float | None) -> str:
    return "-" if kib is None else f"{kib / 1024:,.0f} MiB"


def throughput_rows(records: Records) -> list[str]:
    lines = ["| workers | child, median | results in window | **results / s** | **utilisation** | RSS per worker "
             "(median) | PSS of all workers | API RSS | load at start / after | file |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, record, _, r in _with(records, "throughput"):
        m, child = r["memory"], r["child_s_median"]
        lines.append(f"| {r['workers']} | {'-' if child is None else f'{child:.2f} s'} | {r['results_in_window']} "
                     f"in {r['measure_s']:g} s | {r['results_per_s']:.1f} | {r['utilisation']:.1%} "
                     f"| {_mib(m['worker_rss_kib_median'])} | {_mib(m['workers_pss_kib_sum'])} "
                     f"| {_mib(m['api_rss_kib'])} | {_load(record)} / {_after(r)} | {_file(name, record)} |")
    return lines


def planner_rows(records: Records) -> list[str]:
    lines = ["| active searches (20 teams) | children queued / running | **reconciler pass**: median / p95 (passes) "
             "| `planner.finish` transaction: median / p95 (n) | set-up | load at start / after | file |",
             "|---|---|---|---|---|---|---|"]
    for name, record, _, r in _with(records, "planner"):
        c, p, f = r["candidates_by_status"], r["reconciler_pass"], r["planner_finish"]
        queued, running = c.get(CandidateStatus.QUEUED, 0), c.get(CandidateStatus.RUNNING, 0)
        lines.append(f"| {r['searches']:,} | {queued:,} / {running:,} "
                     f"| {p['median_ms']:,.1f} / **{p['p95_ms']:,.1f} ms** ({p['n']}) "
                     f"| {f['median_ms']:,.1f} / {f['p95_ms']:,.1f} ms ({f['n']}) "
                     f"| {r['setup_s'] + r['claim_s']:,.0f} s "
                     f"| {_load(record)} / {_after(r)} | {_file(name, record)} |")
    return lines


def reads_rows(records: Records) -> list[str]:
    lines = ["| rows / searches (big one) | route | body | median | **p95** | max | load at start / after | file |",
             "|---|---|---|---|---|---|---|---|"]
    for name, record, _, r in _with(records, "reads"):
        load = r["load"]
        size = f"{load['candidates']:,} / {load['searches']:,} ({load['rows_per_search']['big']:,})"
        for key, label in ROUTES.items():
            t = r["routes"][key]
            lines.append(f"| {size} | {label} | {t['body_bytes'] / 1024:,.0f} KiB | {t['median_ms']:,.1f} ms "
                         f"| {t['p95_ms']:,.1f} ms | {t['max_ms']:,.1f} ms | {_load(record)} / {_after(r)} "
                         f"| {_file(name, record)} |")
        p = r["reconciler_pass"]
        lines.append(f"| {size} | reconciler pass over that store (no active search) | | {p['median_ms']:,.1f} ms "
                     f"| {p['p95_ms']:,.1f} ms | {p['max_ms']:,.1f} ms | | {_file(name, record)} |")
    loads = [f"{r['load']['candidates']:,} rows in {r['load']['load_s']:,.0f} s (COPY {r['load']['copy_s']:,.0f} s)"
             f" in {name}" for name, _, _, r in _with(records, "reads")]
    return [*lines, "", "Load time: " + ("; ".join(loads) if loads else "none") + "."]


def redis_rows(records: Records) -> list[str]:
    lines = ["| jobs enqueued | used_memory before → after | **bytes per queued job** | one job's hash | file |",
             "|---|---|---|---|---|"]
    for name, record, _, r in _with(records, "redis"):
        lines.append(f"| {r['jobs']:,} | {r['used_memory_before_bytes']:,} → {r['used_memory_after_bytes']:,} "
                     f"| {r['bytes_per_job']:,.0f} | {r['job_hash_bytes']:,} bytes | {_file(name, record)} |")
    return lines


TABLES: dict[str, tuple[str, Callable[[Records], list[str]]]] = {
    "scale-throughput": ("throughput", throughput_rows),
    "scale-planner": ("planner", planner_rows),
    "scale-reads": ("reads", reads_rows),
    "scale-redis": ("redis", redis_rows),
}


def scale_tables(records: Records) -> dict[str, str]:
    """The scale tables the records give, by marker name (none for a measurement no record holds)."""
    machine = next((r["machine"] for _, r in reversed(records)), None)
    note = "" if machine is None else (f"\n\n{machine['cpus']} CPUs ({machine['platform']}, Python "
                                       f"{machine['python']}); load averages are the 1-minute ones.")
    return {table: "\n".join(rows(records)) + note for table, (prefix, rows) in TABLES.items()
            if _with(records, prefix)}
