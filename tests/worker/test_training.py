import json

import numpy as np
import pytest
import torch

from core.catalog import DatasetSpec
from search_space.build import build_model
from search_space.genome import Genome
from tests.worker.fixtures import TINY_GENOME
from worker.datasets import SplitArrays
from worker.training import (
    EvaluationResult,
    Recipe,
    TensorData,
    TrainingCancelled,
    evaluate,
    make_optimizer,
    make_train_step,
)

SMALL = DatasetSpec("syn-small", "synthetic", options={"n_images": 120})


def test_recipe_round_trip_and_defaults():
    r = Recipe()
    assert r.to_dict() == {"epochs": 10, "batch_size": 64, "lr": 0.001, "patience": 3, "penalty": "accuracy",
                           "seed": 0, "val_fraction": 0.15}
    assert Recipe.from_dict(r.to_dict()) == r
    assert Recipe.from_dict({"epochs": 3}).epochs == 3


@pytest.mark.parametrize(
    ("data", "field"),
    [({"epochs": 0}, "epochs"), ({"penalty": "f1"}, "penalty"), ({"lr": "fast"}, "lr"), ({"warmup": 1}, "warmup"),
     ({"val_fraction": 1.0}, "val_fraction"), ({"batch_size": True}, "batch_size")],
)
def test_recipe_refuses_bad_fields(data, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        Recipe.from_dict(data)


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
                      progress=lambda epoch, loss: seen.append((epoch, loss)))
    assert [e for e, _ in seen] == [1, 2] and all(loss > 0 for _, loss in seen)
    assert result.epochs_run == 2 and result.train_seconds > 0
    assert set(result.val_accuracy) == {"background", "grasp", "dont_grasp", "mean"}
    assert result.penalty == pytest.approx(1 - result.val_accuracy["mean"])
    assert result.val_loss == min(loss for _, loss in seen)
    json.dumps(result.to_dict())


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


def test_nan_scores_serialise_as_null():
    r = EvaluationResult(val_accuracy={"background": 1.0, "grasp": float("nan"), "dont_grasp": 1.0, "mean": 1.0},
                         val_miou=float("nan"), val_loss=0.1, penalty=0.0, epochs_run=1, train_seconds=0.1)
    out = json.loads(json.dumps(r.to_dict()))
    assert out["val_accuracy"]["grasp"] is None and out["val_miou"] is None
