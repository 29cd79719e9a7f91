"""The demo's table of times: a line per ``demo-*.json`` (``benchmarks/bench_demo.py``), its phases and the host's
load around it."""

from __future__ import annotations

from typing import Any


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:,.0f} s"


def demo_times(records: list[tuple[str, dict[str, Any]]]) -> list[str]:
    lines = ["| results file | commit | exit | wall time in all | set-up and start | search | final trainings after it "
             "| exit after the last | load average before / after | what else ran |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in records:
        p, machine = r["phases"], r["machine"]
        before = machine.get("load_average_at_start") or machine["load_average"]  # the older records' key
        load = f"{before[0]:.1f} / {machine['load_average_after'][0]:.1f}"
        lines.append(f"| `{name}` | `{r['commit'][:7]}` | {r['exit_status']} | **{_seconds(r['total_s'])}** "
                     f"| {_seconds(p['setup_s'])} | {_seconds(p['search_s'])} | {_seconds(p['finals_s'])} "
                     f"| {_seconds(p['exit_s'])} | {load} | {r.get('note') or 'nothing recorded'} |")
    return lines
