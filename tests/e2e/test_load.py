"""Load on a real stack, short: concurrent clients of several teams while workers train, and no request fails.

The figures (latency percentiles against the goal) come from ``benchmarks/bench_load.py``,
the same code run longer; here only the absence of errors is asserted.
"""

from __future__ import annotations

import pytest

from benchmarks.bench_load import run

pytestmark = pytest.mark.slow


def test_thirty_clients_for_twenty_seconds_get_no_error_while_workers_train() -> None:
    report = run(clients=30, seconds=20, workers=2, think_s=0.5)
    assert report["errors"] == 0, report["error_examples"]
    kinds = report["kinds"]
    assert set(kinds) == {"GET candidates", "GET search", "GET searches", "POST search"}
    assert all(figures["requests"] > 0 for figures in kinds.values())
    workers = {name: cores for name, cores in report["cpu_cores_used"].items() if name.startswith("load-w")}
    assert len(workers) == 2 and all(cores > 0 for cores in workers.values()), workers  # they trained meanwhile
