"""What the in-process benchmarks share: a search driven to its end with a trainer, and results files."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import select

from benchmarks import inprocess
from core.datasets.catalog import BUILTIN, SYNTHETIC
from core.db.models import Candidate, FinalModel, Run
from core.orchestrator import create_search
from core.states import FinalStatus
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.submission import new_search
from tests.support.planning import stand_in_final, stand_in_result


class StubTrainer:
    """Stand-in results; remembers where each final training was told to write."""

    def __init__(self) -> None:
        self.children = 0
        self.final_dirs: list[Path] = []

    def train_child(self, task, on_epoch, should_stop, should_prune):
        self.children += 1
        on_epoch(1, 0.9, 0.4)  # beats to the planner as a worker's epoch does; no prune search: go on
        assert should_prune() is None
        return stand_in_result(0.5 - 0.01 * self.children)

    def train_final(self, task, out_dir, on_epoch, should_stop):
        self.final_dirs.append(out_dir)
        return stand_in_final()


def _search(tmp_path: Path) -> tuple[object, int]:
    store, team_id = inprocess.open_store(tmp_path / "data")
    request = SearchRequest(dataset="synthetic", flops_multipliers=[0.5, 1.0], generations=2, children=2, epochs=1)
    search_id = create_search(store.session_factory, new_search(team_id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    return store, search_id


def test_drive_trains_every_child_and_every_runs_final_model_where_asked(tmp_path):
    store, search_id = _search(tmp_path)
    trainer = StubTrainer()
    inprocess.drive(store.session_factory, search_id, trainer, finals=tmp_path / "artifacts")
    with store.session_factory() as s:
        runs = s.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).all()
        finals = s.scalars(select(FinalModel).join(Run).where(Run.search_id == search_id)).all()
        slotted = s.scalars(select(Candidate).where(Candidate.search_id == search_id,
                                                    Candidate.slot.is_not(None))).all()
    assert trainer.children == len(slotted) == 2 * 2 * 2
    assert sorted(f.status for f in finals) == [FinalStatus.SUCCEEDED] * 2
    assert trainer.final_dirs == [tmp_path / "artifacts" / f"search-{search_id}" / f"run-{r.id}" for r in runs]


def test_drive_leaves_the_final_trainings_queued_without_a_place_for_their_files(tmp_path):
    store, search_id = _search(tmp_path)
    trainer = StubTrainer()
    inprocess.drive(store.session_factory, search_id, trainer)
    with store.session_factory() as s:
        finals = s.scalars(select(FinalModel).join(Run).where(Run.search_id == search_id)).all()
    assert trainer.final_dirs == [] and sorted(f.status for f in finals) == [FinalStatus.QUEUED] * 2


def test_the_dataset_is_the_builtin_synthetic_or_a_smaller_one_of_the_same_generator():
    assert inprocess.dataset_spec(3000) is BUILTIN[SYNTHETIC]
    small = inprocess.dataset_spec(600)
    assert (small.name, small.kind, small.options, small.path) == ("synthetic-600", SYNTHETIC, {"n_images": 600}, None)

