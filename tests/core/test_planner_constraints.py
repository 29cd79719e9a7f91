"""Memory as a constraint of the search (issue 22, part 2), through the planner and the API, on PostgreSQL and SQLite.

Under the default constraints a child over the device's SRAM (its TFLM arena predicted at the
search's precision) is recorded ``rejected`` with both figures and never trained, like an
over-threshold one; under ``["latency"]`` the same search trains it, as the paper's does.
"""

from __future__ import annotations

import random
from typing import Any

import pytest
from sqlalchemy import select

from core.datasets.catalog import BUILTIN
from core.db.models import Candidate, FinalModel, Run
from core.orchestrator import create_search
from core.states import RANKED, CandidateStatus
from search_space.arena import predicted_arena_bytes
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.tflite_size import predicted_tflite_bytes
from server.schemas.searches import SearchRequest
from server.store import Store
from server.store.devices import DeviceStore
from server.submission import new_search
from tests.server.api.helpers import API
from tests.support.planning import drive, hashed_result

SRAM = {"fp32": 50 * 1024, "int8": 16 * 1024}
"""By precision: over the smallest network's arena (49,477 bytes fp32, 15,749 int8), under that of many of its
mutations."""


def _board(precision: str) -> DeviceProfile:
    return DeviceProfile("smallboard", seconds_per_mflop=0.054, intercept_s=0.2648, sram_bytes=SRAM[precision],
                         flash_bytes=1024 * 1024)


SEARCH: dict[str, Any] = {"dataset": "synthetic", "flops_multipliers": [1.0], "generations": 3, "children": 3,
                          "epochs": 1, "seed": 5, "device": "smallboard", "precision": "fp32"}


def _driven(store: Store, **changes: Any) -> list[Candidate]:
    request = SearchRequest(**{**SEARCH, **changes})
    board = _board(request.precision)
    team, _ = store.create_team(f"memory-{random.randrange(1 << 30)}")
    devices = DeviceStore(store.session_factory)
    devices.create_device(team.id, board)
    resolved = devices.resolve(team.id, board.name)
    assert resolved is not None
    search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"], board,
                                                                request.resolved_space(), device_id=resolved.row_id))
    drive(store.session_factory, search_id, hashed_result)
    with store.session_factory() as s:
        return list(s.scalars(select(Candidate).where(Candidate.search_id == search_id).order_by(Candidate.id)))


@pytest.mark.parametrize("precision", ["fp32", "int8"])
def test_under_the_default_constraints_no_child_over_sram_is_trained(store: Store, precision: str) -> None:
    """At the search's precision: each precision's arena is judged against the board's SRAM, and the run's best
    network, the one final training delivers, is predicted to fit."""
    candidates = _driven(store, precision=precision)
    sram, flash = SRAM[precision], _board(precision).flash_bytes
    for c in candidates:
        genome = Genome.from_dict(c.genome)
        assert c.predicted_arena_bytes == predicted_arena_bytes(genome, precision)
        assert c.predicted_tflite_bytes == predicted_tflite_bytes(genome, precision)
        assert c.fits_device == (c.predicted_arena_bytes <= sram and c.predicted_tflite_bytes <= flash)
    trained = [c for c in candidates if c.slot is not None]
    assert trained and all(c.status in RANKED and c.fits_device for c in trained)
    over = [c for c in candidates if c.rejection_reason and c.rejection_reason.startswith("sram: ")]
    assert over, f"some mutations of the small start genome need more than {sram:,} bytes in {precision}"
    for c in over:
        assert c.status == CandidateStatus.REJECTED and c.slot is None
        assert (c.job_id, c.started_at, c.val_loss, c.epochs_run) == (None, None, None, None)
        assert c.rejection_reason == f"sram: {c.predicted_arena_bytes:,} > {sram:,} bytes ({precision} arena)"
        assert c.predicted_arena_bytes is not None and c.predicted_arena_bytes > sram and not c.fits_device
    with store.session_factory() as s:
        best = s.scalars(select(Candidate).join(FinalModel, FinalModel.candidate_id == Candidate.id)
                         .join(Run, FinalModel.run_id == Run.id).where(Run.search_id == candidates[0].search_id)).all()
        assert best and all(b.fits_device for b in best)


def test_under_latency_alone_the_same_search_trains_children_over_sram(store: Store) -> None:
    candidates = _driven(store, constraints=["latency"])
    assert not [c for c in candidates if c.rejection_reason and not c.rejection_reason.startswith(
        "flops_over_threshold: ")]
    over = [c for c in candidates if c.slot is not None and not c.fits_device]
    assert over and all(c.status in RANKED for c in over)
    assert all(c.predicted_arena_bytes is not None and c.predicted_arena_bytes > SRAM["fp32"] for c in over)


def test_a_search_no_child_of_which_fits_is_refused_naming_the_constraint(api_client, auth) -> None:
    device = {"name": "tinyboard", "seconds_per_mflop": 0.054, "intercept_s": 0.2648, "sram_bytes": 32 * 1024,
              "flash_bytes": 1024 * 1024}
    assert api_client.post(f"{API}/devices", json=device, headers=auth).status_code == 201
    body = {**SEARCH, "device": "tinyboard"}
    for strategy in ("evolution", "random"):
        refused = api_client.post(f"{API}/searches", json={**body, "strategy": strategy}, headers=auth)
        assert refused.status_code == 422, refused.text
        assert refused.json()["detail"] == [{
            "loc": ["body", "constraints"], "type": "value_error",
            "msg": "sram: the smallest network of this search space needs a 49,477-byte fp32 arena, over the "
                   "device's 32,768 bytes"}], refused.json()
    assert api_client.post(f"{API}/searches", json={**body, "precision": "int8"}, headers=auth).status_code == 201
    assert api_client.post(f"{API}/searches", json={**body, "constraints": ["latency"]},
                           headers=auth).status_code == 201
