"""Stand-ins for collaborators, each named as such (the end-to-end tests in tests/e2e use the real ones)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from core import planner
from core.jobs import TrainingTask
from core.orchestrator import create_search, in_transaction
from core.results import EpochRecord, EvaluationResult, FinalTrainingResult
from server.store import Store
from tests.support.planning import stand_in_final, stand_in_result
from worker.progress import EpochCallback, ShouldPrune, ShouldStop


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

    Each call runs ``epochs`` epochs: reports ``(epoch, loss, accuracy)`` through the callback (the accuracy
    ``accuracies[epoch - 1]``, else ``1 - penalty``), calls ``during_epoch(epoch)`` (a test's hook, e.g. to
    cancel the search), then asks ``should_stop`` and raises as the real training does, then ``should_prune``
    and stops there as the real training does. A child's result is
    :func:`tests.support.planning.stand_in_result` of ``penalty`` (given ``accuracies``: of 10 training crops and
    the epochs it ran, with their curve and the prune reason); ``fail_with`` makes training raise instead.
    """

    epochs: int = 2
    penalty: float = 0.25
    fail_with: Exception | None = None
    during_epoch: Callable[[int], None] = lambda epoch: None
    accuracies: list[float] = field(default_factory=list)
    calls: list[TrainingTask] = field(default_factory=list)
    entered: threading.Event = field(default_factory=threading.Event)

    def _epochs(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop,
                should_prune: ShouldPrune | None = None) -> tuple[int, str | None]:
        """Run the epochs; (epochs run, the prune reason that stopped them or ``None``)."""
        from worker.progress import TrainingCancelled

        self.calls.append(task)
        self.entered.set()
        for epoch in range(1, self.epochs + 1):
            accuracy = self.accuracies[epoch - 1] if epoch <= len(self.accuracies) else 1.0 - self.penalty
            on_epoch(epoch, 1.0 / epoch, accuracy)
            self.during_epoch(epoch)
            if should_stop():
                raise TrainingCancelled(f"cancelled after epoch {epoch}")
            if should_prune is not None and (reason := should_prune()) is not None:
                return epoch, reason
        if self.fail_with is not None:
            raise self.fail_with
        return self.epochs, None

    def train_child(self, task: TrainingTask, on_epoch: EpochCallback, should_stop: ShouldStop,
                    should_prune: ShouldPrune | None = None) -> EvaluationResult:
        epochs, reason = self._epochs(task, on_epoch, should_stop, should_prune)
        result = stand_in_result(self.penalty)
        if not self.accuracies:
            return result
        history = [EpochRecord(epoch=e, train_loss=1.0, val_loss=1.0 / e, val_accuracy_mean=a)
                   for e, a in enumerate(self.accuracies[:epochs], 1)]
        return result.model_copy(update={"epochs_run": epochs, "history": history, "prune_reason": reason,
                                         "n_train": 10})

    def train_final(
        self, task: TrainingTask, out_dir: Path, on_epoch: EpochCallback, should_stop: ShouldStop
    ) -> FinalTrainingResult:
        self._epochs(task, on_epoch, should_stop)
        return stand_in_final()
