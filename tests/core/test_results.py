"""Training results: undefined scores are None (never nan), and a result maps onto a candidate's columns."""

from __future__ import annotations

import json

from core.db.models import RESULT_COLUMNS, result_columns, val_accuracy_of
from core.results import EvaluationResult, ValAccuracy


def _result(grasp: float) -> EvaluationResult:
    return EvaluationResult(val_accuracy={"background": 1.0, "grasp": grasp, "dont_grasp": 0.5, "mean": 0.75},
                            val_miou=float("nan"), val_loss=0.1, penalty=0.25, epochs_run=1, train_seconds=0.1,
                            history=[{"epoch": 1, "train_loss": 0.9, "val_loss": float("nan"),
                                      "val_accuracy_mean": 0.75}])


def test_nan_scores_are_none_and_serialise_as_null():
    r = _result(float("nan"))
    assert r.val_accuracy.grasp is None and r.val_miou is None and not r.val_accuracy.complete()
    out = json.loads(json.dumps(r.model_dump()))
    assert out["val_accuracy"]["grasp"] is None and out["val_miou"] is None


def test_a_result_fills_exactly_the_result_columns():
    columns = result_columns(_result(0.5))
    assert tuple(columns) == RESULT_COLUMNS
    assert columns["val_acc_grasp"] == 0.5 and columns["penalty"] == 0.25 and columns["val_miou"] is None
    assert columns["history"] == [{"epoch": 1, "train_loss": 0.9, "val_loss": None, "val_accuracy_mean": 0.75}]


class _Row:
    def __init__(self, **values: float | None) -> None:
        self.__dict__.update(values)


def test_the_api_shows_validation_accuracy_only_when_every_class_is_scored():
    complete = _Row(val_acc_background=1.0, val_acc_grasp=0.5, val_acc_dont_grasp=0.5, val_acc_mean=2 / 3)
    assert val_accuracy_of(complete) == ValAccuracy(background=1.0, grasp=0.5, dont_grasp=0.5, mean=2 / 3)
    partial = _Row(val_acc_background=1.0, val_acc_grasp=None, val_acc_dont_grasp=0.5, val_acc_mean=0.75)
    assert val_accuracy_of(partial) is None
    untrained = _Row(val_acc_background=None, val_acc_grasp=None, val_acc_dont_grasp=None, val_acc_mean=None)
    assert val_accuracy_of(untrained) is None
