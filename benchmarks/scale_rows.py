"""Loading a PostgreSQL store fast with many finished searches' candidates, through the real schema.

The searches are recorded as the API records them (:func:`core.orchestrator.create_search`: a search and
its runs), then given closed generations (one ``INSERT ... SELECT generate_series`` per search, right after it) and
candidate rows by ``COPY``: real genomes and their costs from ``search_space``, mixed statuses as a
finished search has them (succeeded, rejected, cached, failed), results, a learning curve and timestamps.
The searches and runs are then marked ``succeeded`` (each run's best candidate set, as the planner sets it),
so the API's reconciler has nothing to start, and the table is vacuumed and analysed, as autovacuum does after
a bulk of inserts (the visibility map then lets an index answer without reading the table's rows).
"""

from __future__ import annotations

import json
import random
import time
from datetime import UTC, datetime, timedelta
from typing import Any

from benchmarks.scale_common import connect
from core.datasets.catalog import BUILTIN
from core.db.session import sessionmaker_for
from core.orchestrator import create_search
from core.states import RANKED, CandidateStatus
from search_space.cost import genome_cost
from search_space.devices import STM32F746G_DISCO
from search_space.space import random_genome
from server.schemas.searches import SearchRequest
from server.submission import new_search

PER_GENERATION = 50
MULTIPLIERS = [0.5, 1.0]
STATUSES = (CandidateStatus.SUCCEEDED,) * 6 + (CandidateStatus.REJECTED, CandidateStatus.CACHED,
                                               CandidateStatus.FAILED)
COLUMNS = ("search_id", "run_id", "generation_id", "generation", "slot", "genome", "canonical", "hash", "mutation",
           "status", "flops", "params", "predicted_latency_s", "flash_bytes", "peak_ram_bytes", "fits_device",
           "flops_threshold", "rejection_reason", "val_acc_background", "val_acc_grasp", "val_acc_dont_grasp",
           "val_acc_mean", "val_miou", "val_loss", "penalty", "epochs_run", "train_seconds", "images_trained",
           "history", "simulated", "worker", "job_id", "attempts", "created_at", "started_at", "finished_at")


def rows_per_search(total: int, searches: int, big_share: float) -> list[int]:
    """How many rows each search gets: the first ``big_share`` of ``total``, the rest spread evenly."""
    big = round(total * big_share) if searches > 1 else total
    rest, extra = divmod(total - big, max(1, searches - 1))
    return [big] + [rest + (i < extra) for i in range(searches - 1)]


def _genomes(rng: random.Random, n: int) -> list[tuple[str, str, str, Any]]:
    out = []
    for genome in (random_genome(rng) for _ in range(n)):
        out.append((json.dumps(genome.to_dict()), genome.canonical(), genome.hash(), genome_cost(genome)))
    return out


def _row(search_id: int, run_id: int, generation_id: int, index: int, slot: int, rng: random.Random,
         genomes: list[tuple[str, str, str, Any]], at: datetime) -> tuple[Any, ...]:
    genome, canonical, hash_, cost = rng.choice(genomes)
    status = rng.choice(STATUSES)
    trained = status in RANKED
    acc = [rng.uniform(0.3, 0.9) for _ in range(3)]
    mean = sum(acc) / 3
    history = json.dumps([{"epoch": e, "train_loss": 1.5 - 0.2 * e, "val_loss": 1.4 - 0.2 * e,
                           "val_accuracy_mean": mean - 0.05 * (3 - e)} for e in (1, 2, 3)]) if trained else None
    ran = status in (CandidateStatus.SUCCEEDED, CandidateStatus.FAILED)
    return (search_id, run_id, generation_id, index, None if status == CandidateStatus.REJECTED else slot, genome,
            canonical, hash_, "kernel_size of block 1", status.value, cost.flops, cost.params,
            STM32F746G_DISCO.predicted_latency_s(cost.flops), cost.flash_bytes, cost.peak_ram_bytes,
            STM32F746G_DISCO.fits(cost), 13_400_000,
            "over the Flops threshold" if status == CandidateStatus.REJECTED else None,
            *(acc if trained else (None, None, None)), mean if trained else None, 0.8 * mean if trained else None,
            1.2 * (1 - mean) if trained else None, 1 - mean if trained else None, 3 if trained else None,
            rng.uniform(10, 300) if ran else None, 3 * 800 if ran else None, history, False,
            "scale-worker" if ran else None, f"affnas-cand-0-a{slot}" if ran else None, 1 if ran else 0, at,
            at if ran else None, at + timedelta(seconds=30) if ran else None)


def load_candidates(database_url: str, team_id: int, total: int, searches: int, big_share: float,
                    seed: int = 0) -> dict[str, Any]:
    """Record ``searches`` finished searches of team ``team_id`` with ``total`` candidates in all (see the module)."""
    rng = random.Random(seed)
    genomes = _genomes(rng, 2000)
    factory = sessionmaker_for(database_url)
    started = time.perf_counter()
    counts = rows_per_search(total, searches, big_share)
    at = datetime(2026, 12, 1, tzinfo=UTC)
    plans: list[tuple[int, list[tuple[int, int, int]]]] = []
    with connect(database_url) as conn:
        for i, n in enumerate(counts):
            request = SearchRequest(dataset="synthetic", flops_multipliers=MULTIPLIERS, generations=1000,
                                    children=PER_GENERATION, epochs=3, seed=i)
            search_id = create_search(factory, new_search(team_id, request, BUILTIN["synthetic"], STM32F746G_DISCO,
                                                          request.resolved_space()))
            # Its generations at once: a search left without one past the enqueue grace is the API
            # reconciler's to start.
            generations = -(-n // (len(MULTIPLIERS) * PER_GENERATION))
            gens = conn.execute(
                "INSERT INTO generations (run_id, index, status, attempts, rung, created_at, closed_at) "
                "SELECT r.id, g, 'closed', %s, 0, %s, %s FROM runs r, generate_series(1, %s) g "
                "WHERE r.search_id = %s RETURNING id, run_id, index",
                (PER_GENERATION, at, at, generations, search_id)).fetchall()
            plans.append((search_id, sorted(gens, key=lambda g: (g[2], g[1]))))
        searches_s = time.perf_counter() - started
        search_ids = [search_id for search_id, _ in plans]
        with conn.cursor() as cur, cur.copy(f"COPY candidates ({', '.join(COLUMNS)}) FROM STDIN") as copy:
            for (search_id, gens), n in zip(plans, counts, strict=True):
                written = 0
                for generation_id, run_id, index in gens:
                    for slot in range(min(PER_GENERATION, n - written)):
                        copy.write_row(_row(search_id, run_id, generation_id, index, slot, rng, genomes, at))
                    written += min(PER_GENERATION, n - written)
        copy_s = time.perf_counter() - started - searches_s
        conn.execute("UPDATE runs SET status = 'succeeded', best_candidate_id = (SELECT c.id FROM candidates c "
                     "WHERE c.run_id = runs.id AND c.status = 'succeeded' ORDER BY c.penalty, c.id LIMIT 1) "
                     "WHERE search_id = ANY(%s)", (search_ids,))
        conn.execute("UPDATE searches SET status = 'succeeded' WHERE id = ANY(%s)", (search_ids,))
        conn.execute("VACUUM ANALYZE candidates")  # what autovacuum does after a bulk of inserts
        conn.execute("ANALYZE")
    return {"candidates": total, "searches": searches, "rows_per_search": {"big": counts[0], "others": counts[-1]},
            "search_ids": search_ids, "load_s": round(time.perf_counter() - started, 1),
            "searches_s": round(searches_s, 1), "copy_s": round(copy_s, 1)}
