import json

import numpy as np
import pytest
import torch

from core.datasets.catalog import DatasetSpec
from core.recipe import Recipe
from search_space.build import build_model
from search_space.genome import Genome
from tests.worker.fixtures import TINY_GENOME
from worker.datasets import SplitArrays
from worker.progress import TrainingCancelled
from worker.training import FitState, TensorData, evaluate, make_optimizer, make_train_step

SMALL = DatasetSpec("syn-small", "synthetic", options={"n_images": 120})


def test_tensor_data_batches_are_channels_last_views():
    split = SplitArrays(np.full((5, 8, 8, 3), 255, np.uint8), np.ones((5, 4, 4), np.uint8))
    data = TensorData(split)
    x, y = data.batch(torch.tensor([0, 3]))
    assert x.shape == (2, 3, 8, 8) and x.is_contiguous(memory_format=torch.channels_last)
    assert torch.allclose(x, torch.ones_like(x)) and y.dtype == torch.int64 and y.shape == (2, 4, 4)


def test_train_step_lowers_the_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    genome = Genome.from_dict(TINY_GENOME)
    model = build_model(genome)
    step = make_train_step(model, make_optimizer(model, 1e-2))
    x = torch.randn(8, 3, 32, 32).contiguous(memory_format=torch.channels_last)
    y = torch.randint(0, 3, (8, 16, 16))
    first = float(step(x, y))
    for _ in range(30):
        last = float(step(x, y))
    assert last < first * 0.9


def test_evaluate_reports_progress_and_the_contract_fields(tmp_path):
    seen = []
    result = evaluate(Genome.from_dict(TINY_GENOME), SMALL, Recipe(epochs=2, batch_size=16), cache_dir=tmp_path,
                      progress=lambda epoch, loss, accuracy: seen.append((epoch, loss)))
    assert [e for e, _ in seen] == [1, 2] and all(loss > 0 for _, loss in seen)
    assert result.epochs_run == 2 and result.train_seconds > 0
    assert result.val_accuracy.complete()
    assert result.penalty == pytest.approx(1 - (result.val_accuracy.mean or 0.0))
    assert result.val_loss == min(loss for _, loss in seen)
    assert [r.epoch for r in result.history] == [1, 2]
    assert [r.val_loss for r in result.history] == [loss for _, loss in seen]
    assert all(r.train_loss and r.train_loss > 0 and 0 <= (r.val_accuracy_mean or 0) <= 1 for r in result.history)
    best = result.history[result.best_epoch - 1]
    assert best.val_accuracy_mean == pytest.approx(result.val_accuracy.mean)
    json.dumps(result.model_dump())


def test_evaluate_is_seeded(tmp_path):
    recipe = Recipe(epochs=1, batch_size=16, seed=5, penalty="val_loss")
    a = evaluate(Genome.from_dict(TINY_GENOME), SMALL, recipe, cache_dir=tmp_path)
    b = evaluate(Genome.from_dict(TINY_GENOME), SMALL, recipe, cache_dir=tmp_path)
    assert a.val_loss == b.val_loss and a.penalty == a.val_loss


def test_should_stop_cancels_at_the_epoch_end(tmp_path):
    calls = []

    def should_stop():
        calls.append(1)
        return True

    with pytest.raises(TrainingCancelled):
        evaluate(Genome.from_dict(TINY_GENOME), SMALL, Recipe(epochs=5, batch_size=16), cache_dir=tmp_path,
                 should_stop=should_stop)
    assert len(calls) == 1


def test_a_prune_reason_stops_training_after_that_epoch_with_the_result_so_far(tmp_path):
    seen = []

    def should_prune():
        return "hopeless" if len(seen) == 2 else None

    result = evaluate(Genome.from_dict(TINY_GENOME), SMALL, Recipe(epochs=5, batch_size=16), cache_dir=tmp_path,
                      progress=lambda epoch, loss, accuracy: seen.append((epoch, accuracy)), should_prune=should_prune,
                      keep_checkpoint=True)
    assert [e for e, _ in seen] == [1, 2] and result.epochs_run == 2 and result.prune_reason == "hopeless"
    assert [(r.epoch, r.val_accuracy_mean) for r in result.history] == seen  # the accuracies the heartbeat sent
    assert result.best_epoch in (1, 2) and result.val_accuracy.mean == pytest.approx(
        result.history[result.best_epoch - 1].val_accuracy_mean)  # scored at its best epoch so far
    assert result.checkpoint is None  # a pruned child is never a parent: nothing to inherit
    assert evaluate(Genome.from_dict(TINY_GENOME), SMALL, Recipe(epochs=1, batch_size=16),
                    cache_dir=tmp_path).prune_reason is None


def test_a_training_without_a_finite_validation_loss_says_it_diverged():
    state = FitState(epochs_run=3)  # no epoch improved on an infinite loss: every loss was nan
    with pytest.raises(RuntimeError, match="training diverged: the validation loss was not finite in any of 3"):
        state.best_confusion_matrix()
