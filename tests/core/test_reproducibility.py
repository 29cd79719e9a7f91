"""The same seed gives the same genomes, and the same child the same dedup key, as before the core refactor.

A search is driven through the planner with deterministic stand-in results (a child's
penalty is a function of its genome hash), so the genome sequence depends on the
mutation RNG and on selection only. The sequences were recorded before the state,
recipe and planner were rewritten (``golden/genome_sequence.json``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import select

from core import planner
from core.db.models import Candidate, Run
from server.schemas.searches import SearchRequest
from tests.server.api.helpers import API
from tests.support.golden import check_golden
from tests.support.planning import PINNED_SEARCH, PINNED_WORKER, drive, hashed_result

GOLDEN = Path(__file__).with_name("golden")

TIGHT_SEARCH = {"dataset": "synthetic", "flops_multipliers": [0.25, 0.5], "base_flops": 800_000, "generations": 3,
                "children": 2, "epochs": 1, "seed": 3, "constraints": ["latency"]}
"""Thresholds of 200,000 and 400,000 Flops, just above the minimal parent's 191,552: many children are rejected
(by Flops alone, as before memory constraints)."""


def genome_sequence(factory: Any, search_id: int) -> list[str]:
    with factory() as s:
        multipliers = {r.id: r.multiplier for r in s.scalars(select(Run).where(Run.search_id == search_id))}
        rows = s.scalars(select(Candidate).where(Candidate.search_id == search_id)).all()
        ordered = sorted(rows, key=lambda c: (multipliers[c.run_id], c.generation, c.slot is None, c.slot or 0, c.id))
        return [f"x{multipliers[c.run_id]} g{c.generation} {c.slot} {c.status} {c.hash}" for c in ordered]


def test_a_seed_gives_the_same_genomes(api_client, auth, store):
    sequences = {}
    for name, body in (("search", PINNED_SEARCH), ("tight search", TIGHT_SEARCH)):
        response = api_client.post(f"{API}/searches", json=body, headers=auth)
        assert response.status_code == 201, response.text
        drive(store.session_factory, response.json()["id"], hashed_result, PINNED_WORKER)
        sequences[name] = genome_sequence(store.session_factory, response.json()["id"])
    check_golden(GOLDEN / "genome_sequence.json", sequences)


def test_the_dedup_cache_key_is_unchanged():
    recipe = SearchRequest(dataset="synthetic", generations=1, children=1, epochs=3, seed=5, lr=1).recipe()
    dataset = {"name": "synthetic", "kind": "synthetic", "path": None, "options": {}}
    key = planner.result_cache_key("0123456789abcdef", dataset, recipe.child_training())
    assert key == "89a346048218b2e382d4846bae01bab6a32cebf0bb30fa0bac8c7906995500b9"
