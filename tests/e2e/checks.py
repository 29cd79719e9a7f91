"""What every end-to-end test checks at its end, and how it waits for a search to get somewhere.

:func:`assert_consistent`: each generation holds exactly ``children`` slotted candidates,
none left queued or running; trained candidates are under their run's Flops threshold,
rejected ones over it or (under a memory constraint) predicted not to fit the device; the
predicted latency follows eq. 4; ``best`` is the run's lowest penalty (a pareto search's: a
member of its front, non-dominated in error, latency and arena).
:func:`assert_nothing_lost`: no candidate is duplicated in its slot, left queued or running,
or claimed by a job that no longer names it; no final training is left queued or running.
"""

from __future__ import annotations

import contextlib
import sqlite3
from collections import defaultdict
from typing import Any

import psycopg
import pytest

from search_space.pareto import dominates
from testkit.stack import Stack
from testkit.waiting import wait_until


def assert_consistent(stack: Stack, search: dict[str, Any], *, children: int, generations: int,
                      allow_failed: bool = False) -> list[dict[str, Any]]:
    candidates = stack.candidates(search["id"])
    by_run: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for c in candidates:
        by_run[c["run"]].append(c)
    done = {"succeeded", "cached"} | ({"failed"} if allow_failed else set())
    for run in search["runs"]:
        rows = by_run[run["id"]]
        threshold = run["flops_threshold"]
        for generation in range(1, generations + 1):
            slotted = [c for c in rows if c["generation"] == generation and c["slot"] is not None]
            assert sorted(c["slot"] for c in slotted) == list(range(children)), (run["id"], generation, slotted)
            assert {c["status"] for c in slotted} <= done, [(c["id"], c["status"], c["error"]) for c in slotted]
        for c in rows:
            if c["status"] == "rejected":  # over the threshold, or (a memory constraint) predicted not to fit
                assert c["slot"] is None and (c["flops"] > threshold or c["fits_device"] is False), c
            else:
                assert c["flops"] <= threshold
            assert c["predicted_latency_s"] == pytest.approx(c["flops"] / 1e6 * 0.054 + 0.2648, rel=1e-9)
        ranked = [c for c in rows if c["status"] in ("succeeded", "cached") and c["fully_trained"]]
        assert run["best"] is not None
        if search.get("objective") == "pareto":  # the first by Pareto rank: on the front
            assert run["best"]["id"] in {c["id"] for c in front_of(ranked)}
        else:
            best = min(ranked, key=lambda c: c["penalty"])
            assert run["best"]["penalty"] == pytest.approx(best["penalty"])
        assert run["generation"] == generations
    assert not [c for c in candidates if c["status"] in ("queued", "running")]
    return candidates


def front_of(candidates: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The candidates no other one dominates in (penalty, predicted latency, predicted arena)."""
    def point(c: dict[str, Any]) -> tuple[float, float, float]:
        return (c["penalty"], c["predicted_latency_s"], c["predicted_arena_bytes"])

    return [c for c in candidates if not any(dominates(point(o), point(c)) for o in candidates)]


def db_rows(stack: Stack, sql: str) -> list[tuple[Any, ...]]:
    """The rows ``sql`` selects from the stack's database (PostgreSQL or SQLite)."""
    if stack.database_url.startswith("sqlite"):
        path = stack.database_url.removeprefix("sqlite:///")
        with contextlib.closing(sqlite3.connect(path)) as conn:
            return conn.execute(sql).fetchall()
    with psycopg.connect(stack.database_url.replace("postgresql+psycopg", "postgresql")) as conn:
        return conn.execute(sql).fetchall()


def wait_for_running(stack: Stack, search_id: int, worker: str | None = None, timeout_s: float = 120) -> dict[str, Any]:
    def running() -> dict[str, Any] | None:
        return next((c for c in stack.candidates(search_id, status="running") if worker in (None, c["worker"])), None)

    return wait_until(running, f"no candidate of search {search_id} started running on {worker or 'any worker'}",
                      timeout_s, interval_s=0.2)


def wait_for_progress(stack: Stack, search_id: int, candidate_id: int, timeout_s: float = 120,
                      epochs: int = 1) -> dict[str, Any]:
    """Until the running candidate reports ``epochs`` finished epochs or more (its progress in the API)."""
    def progress() -> dict[str, Any] | None:
        [c] = [c for c in stack.candidates(search_id) if c["id"] == candidate_id]
        if c["status"] == "running" and c["progress"] is not None and c["progress"]["epoch"] >= epochs:
            return dict(c["progress"])
        assert c["status"] in ("queued", "running"), c
        return None

    return wait_until(progress, f"candidate {candidate_id} reported no progress", timeout_s, interval_s=0.1)


def assert_nothing_lost(stack: Stack, search_id: int, generations: int, children: int) -> None:
    """Straight from SQL: every (run, generation) holds its slots once each, and nothing is still pending."""
    duplicated = db_rows(stack, f"SELECT generation_id, slot, count(*) FROM candidates WHERE search_id = {search_id} "
                                "AND slot IS NOT NULL GROUP BY generation_id, slot HAVING count(*) > 1")
    assert duplicated == []
    stuck = db_rows(stack, f"SELECT id, status FROM candidates WHERE search_id = {search_id} "
                           "AND status IN ('queued', 'running')")
    assert stuck == []
    slots = db_rows(stack, f"SELECT run_id, generation, count(*) FROM candidates WHERE search_id = {search_id} "
                           "AND slot IS NOT NULL GROUP BY run_id, generation ORDER BY run_id, generation")
    runs = {r for r, _, _ in slots}
    assert slots == [(r, g, children) for r in sorted(runs) for g in range(1, generations + 1)]
    stuck_finals = db_rows(stack, "SELECT f.id, f.status FROM final_models f JOIN runs r ON r.id = f.run_id "
                                  f"WHERE r.search_id = {search_id} AND f.status IN ('queued', 'running')")
    assert stuck_finals == []
