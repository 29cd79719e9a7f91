"""Stand-ins for collaborators, each named as such (the end-to-end tests in tests/e2e use the real ones)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from core import planner
from core.jobs import TrainingTask
from core.orchestrator import create_search, in_transaction
from core.results import EvaluationResult, FinalTrainingResult
from server.store import Store
from tests.support.planning import stand_in_final, stand_in_result
from worker.trainer import EpochCallback, ShouldStop


@dataclass
class RecordingOrchestrator:
    """Records the calls the API makes; ``create_search`` and ``cancel_search`` write through the planner as the real
    one does."""

    store: Store
    started: list[int] = field(default_factory=list)
    cancelled: list[int] = field(default_factory=list)

    def create_search(self, new: planner.NewSearch) -> int:
        return create_search(self.store.session_factory, new)

    def start_search(self, search_id: int) -> None:
        self.started.append(search_id)

    def cancel_search(self, search_id: int) -> None:
        self.cancelled.append(search_id)
        in_transaction(self.store.session_factory, lambda s: planner.cancel_search(s, search_id))


@dataclass
class StubTrainer:
    """Stands in for the training step (:class:`worker.trainer.TorchTrainer`): no torch, no data.

    Each call runs ``epochs`` epochs: reports ``(epoch, loss)`` through the callback, calls
    ``during_epoch(epoch)`` (a test's hook, e.g. to cancel the search), then asks
    ``should_stop`` and raises as the real training does. A child's result is
    :func:`tests.support.planning.stand_in_result` of ``penalty``; ``fail_with`` makes
    training raise instead.
    """

    epochs: int = 2
    penalty: float = 0.25
    fail_with: Exception | None = None
    during_epoch: Callable[[int], None] = lambda epoch: None
    calls: list[TrainingTask] = field(default_factory=list)
    entered: threading.Event = field(default_factory=threading.Event)

    def _epochs(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop) -> None:
        from worker.trainer import TrainingCancelled

        self.calls.append(task)
        self.entered.set()
        for epoch in range(1, self.epochs + 1):
            on_epoch(epoch, 1.0 / epoch)
            self.during_epoch(epoch)
            if should_stop():
                raise TrainingCancelled(f"cancelled after epoch {epoch}")
        if self.fail_with is not None:
            raise self.fail_with

    def train_child(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop) -> EvaluationResult:
        self._epochs(task, on_epoch, should_stop)
        return stand_in_result(self.penalty)

    def train_final(
        self, task: TrainingTask, out_dir: Path, on_epoch: EpochCallback, should_stop: ShouldStop
    ) -> FinalTrainingResult:
        self._epochs(task, on_epoch, should_stop)
        return stand_in_final()
