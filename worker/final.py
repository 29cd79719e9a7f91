"""Final training of a run's best architecture, its test metrics and its artifacts.

Seed paper §IV.B: up to the recipe's ``final_epochs`` (100) epochs, Adam at the recipe's learning
rate (1e-3), the learning rate reduced on a validation-loss plateau
(:data:`LR_FACTOR`, :data:`LR_PATIENCE`), early stopping on the validation loss
(:data:`STOP_PATIENCE`) and the best epoch's weights restored. Then, on the test split
only: per-class pixel accuracy, IoU and mIoU, F^w_beta per class, and the grasp
descriptor errors. Artifacts written to ``out_dir``:

- ``weights.pt``: the model's ``state_dict``;
- ``model.onnx``: input ``input``, float32 NCHW ``(N, 3, S, S)`` with RGB scaled to
  [-1, 1]; output ``logits`` ``(N, 3, m, m)``; checked against onnxruntime;
- ``metrics.json``: the test metrics and how they were obtained;
- ``overlay.png``: example test crops with ground-truth and predicted masks (Fig. 5);
- ``model.tflite`` and ``model_int8.tflite``: fp32 and full-int8 TensorFlow Lite, measured
  by TensorFlow Lite Micro (:mod:`worker.final_tflite`; only with ``affnas[tflite]``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from core.artifacts import ARTIFACT_FILES
from core.datasets.catalog import DatasetSpec
from core.recipe import Recipe
from core.results import FinalTrainingResult
from search_space.build import build_model
from search_space.cost import genome_cost
from search_space.genome import Genome
from worker.datasets import load_splits
from worker.descriptors import grasp_descriptor_errors
from worker.export import export_onnx
from worker.final_tflite import tflite_stage
from worker.metrics import BETA2, confusion_matrix, mean_iou, per_class_accuracy, per_class_iou, weighted_f_per_class
from worker.overlay import save_overlay
from worker.progress import EpochCallback, ShouldStop
from worker.tensor_data import tensor_splits
from worker.training import fit, make_optimizer, predict

LR_FACTOR = 0.5
LR_PATIENCE = 3
STOP_PATIENCE = 8


def _clean(value: Any) -> Any:
    """JSON-safe copy: ``nan`` becomes ``None``."""
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def score_predictions(targets: np.ndarray, preds: np.ndarray) -> dict[str, Any]:
    """Every test-split score of one model's predictions (``N x m x m`` class ids)."""
    confusion = confusion_matrix(targets, preds)
    return {
        "test_accuracy": per_class_accuracy(confusion),
        "test_iou": per_class_iou(confusion),
        "test_miou": mean_iou(confusion),
        "test_weighted_f": weighted_f_per_class(targets, preds),
        "weighted_f_beta2": BETA2,
        "grasp_descriptors": grasp_descriptor_errors(targets, preds),
    }


def train_final_model(
    genome: Genome,
    spec: DatasetSpec,
    recipe: Recipe,
    out_dir: Path,
    *,
    cache_dir: Path,
    threads: int = 1,
    progress: EpochCallback | None = None,
    should_stop: ShouldStop | None = None,
) -> FinalTrainingResult:
    """Train ``genome`` to convergence, score it on the test split, and write its artifacts to ``out_dir``.

    Up to ``recipe.final_epochs`` epochs. ``progress(epoch, val_loss, val_accuracy_mean)`` after every epoch;
    ``should_stop()`` after every epoch raises :class:`worker.progress.TrainingCancelled`.
    Raises ``RuntimeError`` when the ONNX export disagrees with PyTorch by more than the tolerance.
    """
    max_epochs = recipe.final_epochs
    torch.set_num_threads(threads)
    splits = load_splits(spec, genome.input_size, cache_dir=cache_dir, seed=recipe.seed,
                         val_fraction=recipe.val_fraction)
    train, val, test = tensor_splits(splits.train, splits.val, splits.test)
    torch.manual_seed(recipe.seed)
    model = build_model(genome, channels_last=True)
    optimizer = make_optimizer(model, recipe.lr)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=LR_FACTOR, patience=LR_PATIENCE)
    start = time.perf_counter()
    state = fit(model, optimizer, train, val, max_epochs=max_epochs, patience=STOP_PATIENCE,
                batch_size=recipe.batch_size, seed=recipe.seed, keep_weights=True, scheduler=scheduler,
                progress=progress, should_stop=should_stop)
    train_seconds = time.perf_counter() - start
    state.best_confusion_matrix()  # raises if training diverged
    assert state.best_weights is not None  # kept with the best epoch
    model.load_state_dict(state.best_weights)
    _, preds = predict(model, test)
    targets = np.asarray(splits.test.masks)

    out_dir.mkdir(parents=True, exist_ok=True)
    weights_path, onnx_path = out_dir / ARTIFACT_FILES["weights"].name, out_dir / ARTIFACT_FILES["onnx"].name
    metrics_path, overlay_path = out_dir / ARTIFACT_FILES["metrics"].name, out_dir / ARTIFACT_FILES["overlay"].name
    torch.save(model.state_dict(), weights_path)
    onnx_check = export_onnx(model, genome.input_size, test.batch(torch.arange(min(len(test), 16)))[0], onnx_path)
    save_overlay(splits.test.images, targets, preds, overlay_path)
    tflite = tflite_stage(model, genome, lambda i: train.batch(i)[0], len(train), lambda i: test.batch(i)[0],
                          targets, out_dir)
    metrics = _clean({
        **score_predictions(targets, preds),
        "epochs_run": state.epochs_run,
        "best_epoch": state.best_epoch,
        "best_val_loss": state.best_loss,
        "history": [record.model_dump() for record in state.history],
        "train_seconds": train_seconds,
        "n_train": len(train), "n_val": len(val), "n_test": len(test),
        "skipped": splits.skipped,
        "genome": genome.to_dict(),
        "genome_hash": genome.hash(),
        "flops": genome_cost(genome).flops,
        "dataset": spec.name,
        "recipe": recipe.child_training(),
        "schedule": {"max_epochs": max_epochs, "lr_factor": LR_FACTOR, "lr_patience": LR_PATIENCE,
                     "stop_patience": STOP_PATIENCE},
        "onnx": onnx_check,
        "tflite": tflite,
        "input": "RGB, float32 NCHW, scaled to [-1, 1] (x / 127.5 - 1)",
    })
    tmp = metrics_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    tmp.replace(metrics_path)
    return FinalTrainingResult(metrics=metrics, artifacts=read_artifacts(out_dir))


def read_artifacts(out_dir: Path) -> dict[str, bytes]:
    """The bytes of every artifact file written to ``out_dir``, by kind (the store keeps them).

    Every required file must be there; an optional one (the TFLite files) is read when it is.
    """
    return {kind: (out_dir / file.name).read_bytes() for kind, file in ARTIFACT_FILES.items()
            if file.required or (out_dir / file.name).is_file()}
