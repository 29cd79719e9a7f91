"""Pins taken before the core refactor: the same seed gives the same genomes, the API the same bytes.

A short search is driven through the planner with deterministic stand-in results (the
penalty of a child is a function of its genome hash), so the genome sequence depends on
the mutation RNG and on selection only. The API answers of that search are compared
with a golden file, with timestamps masked.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select

from core import planner
from core.db.models import Candidate, Run
from core.orchestrator import in_transaction
from tests.server.api.helpers import API

GOLDEN = Path(__file__).with_name("golden")
UPDATE = os.environ.get("AFFNAS_UPDATE_GOLDEN") == "1"
TIMESTAMP = re.compile(r'"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?(Z|[+-]\d\d:\d\d)?"')


def stand_in_penalty(genome_hash: str) -> float:
    return int(genome_hash[:8], 16) / 2**32


def stand_in_result(genome_hash: str) -> dict[str, Any]:
    p = stand_in_penalty(genome_hash)
    acc = {"background": 1 - p / 2, "grasp": 1 - p, "dont_grasp": 1 - 1.5 * p, "mean": 1 - p}
    return {"val_accuracy": acc, "val_miou": 1 - p, "val_loss": 2 * p, "penalty": p, "epochs_run": 2,
            "train_seconds": 1.25}


def drive(factory: Any, search_id: int) -> None:
    """Claim and finish every job the planner hands out, finals included, until none is left."""
    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    while jobs:
        job = jobs.pop(0)
        if job.kind == "train":
            with factory.begin() as s:
                row = planner.claim_candidate(s, job.target_id, job.job_id, "pin-worker")
                assert row is not None
                genome_hash = row.hash
            jobs += in_transaction(factory, lambda s, job=job, h=genome_hash: planner.finish_candidate(
                s, job.target_id, job.job_id, result=stand_in_result(h), error=None))
        else:
            with factory.begin() as s:
                assert planner.claim_final(s, job.target_id, job.job_id, "pin-worker") is not None
            outcome = {"metrics": {"test_accuracy": {"background": 0.9, "grasp": 0.5, "dont_grasp": 0.25,
                                                     "mean": 0.55}},
                       "weights_path": "/nonexistent/weights.pt", "onnx_path": "/nonexistent/model.onnx",
                       "metrics_path": "/nonexistent/metrics.json", "overlay_path": "/nonexistent/overlay.png"}
            in_transaction(factory, lambda s, job=job, o=outcome: planner.finish_final(
                s, job.target_id, job.job_id, outcome=o, error=None))


def genome_sequence(factory: Any, search_id: int) -> list[str]:
    with factory() as s:
        multipliers = {r.id: r.multiplier for r in s.scalars(select(Run).where(Run.search_id == search_id))}
        rows = s.scalars(select(Candidate).where(Candidate.search_id == search_id)).all()
        ordered = sorted(rows, key=lambda c: (multipliers[c.run_id], c.generation, c.slot is None, c.slot or 0, c.id))
        return [f"x{multipliers[c.run_id]} g{c.generation} {c.slot} {c.status} {c.hash}" for c in ordered]


def check_golden(name: str, value: Any) -> None:
    text = TIMESTAMP.sub('"<timestamp>"', json.dumps(value, indent=1, sort_keys=False)) + "\n"
    path = GOLDEN / name
    if UPDATE:
        path.parent.mkdir(exist_ok=True)
        path.write_text(text, encoding="utf-8")
        pytest.skip(f"wrote {path}")
    assert text == path.read_text(encoding="utf-8"), f"{name} differs from {path}"


SEARCH = {"dataset": "synthetic", "flops_multipliers": [0.25, 1.0], "generations": 4, "children": 4, "epochs": 2,
          "seed": 11}


TIGHT_SEARCH = {"dataset": "synthetic", "flops_multipliers": [0.25, 0.5], "base_flops": 800_000, "generations": 3,
                "children": 2, "epochs": 1, "seed": 3}
"""Thresholds of 200,000 and 400,000 Flops, just above the minimal parent's 191,552: many children are rejected."""


def test_a_seed_gives_the_same_genomes(api_client, auth, store):
    sequences = {}
    for name, body in (("search", SEARCH), ("tight search", TIGHT_SEARCH)):
        response = api_client.post(f"{API}/searches", json=body, headers=auth)
        assert response.status_code == 201, response.text
        drive(store.session_factory, response.json()["id"])
        sequences[name] = genome_sequence(store.session_factory, response.json()["id"])
    check_golden("genome_sequence.json", sequences)


def test_the_api_answers_the_same_bytes(api_client, auth, store):
    answers: dict[str, Any] = {}
    submitted = api_client.post(f"{API}/searches", json=SEARCH, headers=auth)
    answers["POST /searches"] = [submitted.status_code, submitted.json()]
    search_id = submitted.json()["id"]
    drive(store.session_factory, search_id)
    for label, path, params in [
        ("GET /searches/{id}", f"/searches/{search_id}", {}),
        ("GET /searches", "/searches", {}),
        ("GET candidates", f"/searches/{search_id}/candidates", {"limit": 500}),
        ("GET candidates sorted", f"/searches/{search_id}/candidates",
         {"status": ["succeeded", "cached"], "sort": "-val_accuracy.mean", "limit": 5, "offset": 1}),
        ("GET candidates rejected", f"/searches/{search_id}/candidates", {"status": "rejected", "run": 1}),
        ("GET /datasets", "/datasets", {}),
        ("GET unknown search", "/searches/999", {}),
        ("GET bad sort", f"/searches/{search_id}/candidates", {"sort": "nope"}),
        ("GET bad limit", "/searches", {"limit": 0}),
        ("GET artifact missing", f"/searches/{search_id}/runs/1/model.onnx", {}),
    ]:
        response = api_client.get(f"{API}{path}", params=params, headers=auth)
        answers[label] = [response.status_code, response.json()]
    cancelled = api_client.post(f"{API}/searches/{search_id}/cancel", headers=auth)
    answers["POST cancel finished"] = [cancelled.status_code, cancelled.json()]
    bad = api_client.post(f"{API}/searches", json={**SEARCH, "children": 0, "flops_multipliers": [9]}, headers=auth)
    answers["POST bad search"] = [bad.status_code, bad.json()]
    unauthorized = api_client.get(f"{API}/searches")
    answers["GET no key"] = [unauthorized.status_code, unauthorized.json()]
    check_golden("api_answers.json", answers)


def test_the_dedup_cache_key_is_unchanged():
    from server.schemas import SearchRequest

    request = SearchRequest(dataset="synthetic", generations=1, children=1, epochs=3, seed=5, lr=1)

    class _Search:
        recipe = request.recipe()
        epochs = 3
        seed = 5

    dataset = {"name": "synthetic", "kind": "synthetic", "path": None, "options": {}}
    key = planner.cache_key("0123456789abcdef", dataset, planner.training_recipe(_Search()))  # type: ignore[arg-type]
    assert key == "89a346048218b2e382d4846bae01bab6a32cebf0bb30fa0bac8c7906995500b9"
