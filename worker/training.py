"""Child training: the recipe, the training step, the epoch loop, and :func:`evaluate`.

The step is a bare tuned PyTorch loop: each batch comes from :class:`worker.tensor_data.TensorData`
(shuffled indices of a split held in memory as one contiguous NHWC float tensor when it is small,
otherwise read from the memory-mapped cache per batch; either way an NCHW view that is already
channels_last), and :func:`make_train_step` does ``zero_grad(set_to_none=True)``, forward,
cross-entropy on the logits at mask size, backward and an Adam step. No DataLoader, no worker
processes. ``affnas bench-train`` times this very step function.
"""

from __future__ import annotations

import copy
import json
import time
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from core.datasets.catalog import DatasetSpec
from core.jobs import ParentWeights
from core.recipe import Recipe
from core.results import EpochRecord, EvaluationResult, ValAccuracy
from search_space.build import build_model
from search_space.genome import Genome
from worker import checkpoints
from worker.datasets import load_splits
from worker.metrics import confusion_matrix, mean_iou, per_class_accuracy
from worker.progress import EpochCallback, ShouldPrune, ShouldStop, TrainingCancelled
from worker.proxies import score_proxies
from worker.tensor_data import TensorData, tensor_splits
from worker.training_state import FitState

EVAL_BATCH = 64
"""Images per forward pass of :func:`predict` (the validation pass, the test split): the default recipe's training
batch. At 256 the validation pass of a 64 px child on the real-size dataset raised the process's resident memory by
about 120 MiB (freed activations stay with a worker: :mod:`worker.allocator`) and took more CPU time, not less
(0.6 s against 0.7-1.3 s for 1,237 crops); at 64 it adds nothing to the training's high-water mark."""

TrainStep = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def make_optimizer(model: nn.Module, lr: float) -> torch.optim.Optimizer:
    return torch.optim.Adam(model.parameters(), lr=lr, foreach=True)


def make_train_step(model: nn.Module, optimizer: torch.optim.Optimizer) -> TrainStep:
    """One optimisation step on a batch; returns the (detached) mean cross-entropy."""

    def step(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        optimizer.zero_grad(set_to_none=True)
        loss = F.cross_entropy(model(x), y)
        loss.backward()
        optimizer.step()
        return loss.detach()

    return step


def train_epoch(step: TrainStep, data: TensorData, batch_size: int, generator: torch.Generator) -> float:
    """One pass over shuffled batches (the last, partial batch is dropped when there is a full one)."""
    order = torch.randperm(len(data), generator=generator)
    n_batches = max(1, len(data) // batch_size)
    total = torch.zeros(())
    for b in range(n_batches):
        x, y = data.batch(order[b * batch_size : (b + 1) * batch_size])
        total += step(x, y)
    return float(total) / n_batches


@torch.inference_mode()
def predict(model: nn.Module, data: TensorData, batch_size: int = EVAL_BATCH) -> tuple[float, np.ndarray]:
    """(mean pixel cross-entropy, ``N x m x m`` uint8 predicted class ids) in eval mode."""
    model.eval()
    loss_sum, preds = 0.0, []
    for start in range(0, len(data), batch_size):
        x, y = data.batch(torch.arange(start, min(start + batch_size, len(data))))
        logits = model(x)
        loss_sum += float(F.cross_entropy(logits, y, reduction="sum"))
        preds.append(logits.argmax(dim=1).to(torch.uint8).numpy())
    model.train()
    return loss_sum / data.pixels, np.concatenate(preds)


def fit(
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    train: TensorData,
    val: TensorData,
    *,
    max_epochs: int,
    patience: int,
    batch_size: int,
    seed: int,
    keep_weights: bool = False,
    scheduler: torch.optim.lr_scheduler.ReduceLROnPlateau | None = None,
    progress: EpochCallback | None = None,
    should_stop: ShouldStop | None = None,
    should_prune: ShouldPrune | None = None,
    state: FitState | None = None,
    generator: torch.Generator | None = None,
) -> FitState:
    """Train with early stopping on validation loss; ``progress(epoch, val_loss, val_accuracy_mean)`` after every
    epoch.

    ``should_stop()`` is asked after every epoch; when it says True, :class:`TrainingCancelled`
    is raised. Then ``should_prune()``: a reason stops training there, as early stopping does, and
    is kept in the state. With ``keep_weights`` the best epoch's weights are kept in the returned state.
    Given the ``state`` and shuffling ``generator`` of an earlier call (a resumed checkpoint),
    training goes on after ``state.epochs_run`` epochs up to ``max_epochs`` in all.
    """
    step = make_train_step(model, optimizer)
    generator = generator if generator is not None else torch.Generator().manual_seed(seed)
    state = state if state is not None else FitState()
    model.train()
    for epoch in range(state.epochs_run + 1, max_epochs + 1):
        state.train_loss = train_epoch(step, train, batch_size, generator)
        val_loss, preds = predict(model, val)
        state.epochs_run = epoch
        confusion = confusion_matrix(val.targets(), preds)
        record = EpochRecord(epoch=epoch, train_loss=state.train_loss, val_loss=val_loss,
                             val_accuracy_mean=per_class_accuracy(confusion)["mean"])
        state.history.append(record)
        if scheduler is not None:
            scheduler.step(val_loss)
        if val_loss < state.best_loss:
            state.best_loss, state.best_epoch = val_loss, epoch
            state.best_confusion = confusion
            if keep_weights:
                state.best_weights = copy.deepcopy(model.state_dict())
        if progress is not None:
            progress(epoch, val_loss, record.val_accuracy_mean)
        if should_stop is not None and should_stop():
            raise TrainingCancelled(f"cancelled after epoch {epoch}")
        if should_prune is not None and (reason := should_prune()) is not None:
            state.prune_reason = reason
            break
        if epoch - state.best_epoch >= patience:
            break
    return state


def penalty_of(recipe: Recipe, val_accuracy: dict[str, float], val_loss: float) -> float:
    """P_f, the value a search minimises: 1 - mean per-class accuracy, or the validation loss."""
    return val_loss if recipe.penalty == "val_loss" else 1.0 - val_accuracy["mean"]


PREPARED_CACHE_SIZE = 2
"""(dataset, input size, split) combinations a worker process keeps as ready tensors between children."""
_prepared: OrderedDict[str, tuple[int, TensorData, TensorData]] = OrderedDict()


def prepared_splits(
    spec: DatasetSpec, input_size: int, cache_dir: Path, seed: int, val_fraction: float
) -> tuple[int, TensorData, TensorData]:
    """(skipped, train, val) tensors, reused across the children a worker process trains.

    A worker trains child after child on the same dataset and, mostly, the same input
    size; the tensors are read-only, so the last :data:`PREPARED_CACHE_SIZE` are kept. Each pair
    holds at most :data:`worker.tensor_data.DENSE_MAX_BYTES` in memory (:func:`tensor_splits`).
    """
    key = json.dumps([spec.to_dict(), input_size, str(cache_dir), seed, val_fraction], sort_keys=True)
    if key in _prepared:
        _prepared.move_to_end(key)
        return _prepared[key]
    splits = load_splits(spec, input_size, cache_dir=cache_dir, seed=seed, val_fraction=val_fraction)
    train, val = tensor_splits(splits.train, splits.val)
    entry = (splits.skipped, train, val)
    _prepared[key] = entry
    while len(_prepared) > PREPARED_CACHE_SIZE:
        _prepared.popitem(last=False)
    return entry


def evaluate(
    genome: Genome,
    spec: DatasetSpec,
    recipe: Recipe,
    *,
    cache_dir: Path,
    threads: int = 1,
    progress: EpochCallback | None = None,
    should_stop: ShouldStop | None = None,
    should_prune: ShouldPrune | None = None,
    epochs: int | None = None,
    resume: bytes | None = None,
    parent: ParentWeights | None = None,
    keep_checkpoint: bool = False,
    proxies: bool = False,
) -> EvaluationResult:
    """Train ``genome`` on ``spec`` as a search trains a child and score it on validation.

    Adam(lr), up to ``epochs`` (default ``recipe.epochs``) epochs with early stopping on
    validation loss (``recipe.patience``), seeded by ``recipe.seed``; scores are those of the
    best epoch. ``resume`` (a checkpoint of this genome, :mod:`worker.checkpoints`) goes on
    from where an earlier rung stopped; ``parent`` starts from the parent's trained weights
    wherever the shapes match (the result says what was inherited). With ``keep_checkpoint``
    the result carries the checkpoint after the last epoch (unless it was pruned). With ``proxies`` the zero-cost
    proxies of the untrained network are scored first (:func:`worker.proxies.score_proxies`).
    ``progress(epoch, val_loss, val_accuracy_mean)`` is called after every epoch; ``should_stop()`` is checked
    after every epoch and raises :class:`TrainingCancelled`; a reason from ``should_prune()`` stops training after
    that epoch and the result, of the epochs trained, carries it (``prune_reason``). Dataset problems raise
    :class:`worker.datasets.DatasetError`.
    """
    torch.set_num_threads(threads)
    start = time.perf_counter()
    skipped, train, val = prepared_splits(spec, genome.input_size, cache_dir, recipe.seed, recipe.val_fraction)
    data_seconds = time.perf_counter() - start
    proxy_scores = score_proxies(genome, train, recipe.seed) if proxies else None
    torch.manual_seed(recipe.seed)
    model = build_model(genome, channels_last=True)
    optimizer = make_optimizer(model, recipe.lr)
    generator = torch.Generator().manual_seed(recipe.seed)
    state, seconds_before, inherited = FitState(), 0.0, None
    if resume is not None:
        state, seconds_before = checkpoints.resume(resume, genome, model, optimizer, generator)
    elif parent is not None:
        inherited = checkpoints.inherit(model, genome, parent.genome, parent.checkpoint, parent.candidate_id)
    start = time.perf_counter()
    state = fit(model, optimizer, train, val, max_epochs=epochs or recipe.epochs, patience=recipe.patience,
                batch_size=recipe.batch_size, seed=recipe.seed, progress=progress, should_stop=should_stop,
                should_prune=should_prune, state=state, generator=generator)
    train_seconds = seconds_before + time.perf_counter() - start
    confusion = state.best_confusion_matrix()
    accuracy = per_class_accuracy(confusion)
    return EvaluationResult(
        val_accuracy=ValAccuracy(**accuracy),
        val_miou=mean_iou(confusion),
        val_loss=state.best_loss,
        penalty=penalty_of(recipe, accuracy, state.best_loss),
        epochs_run=state.epochs_run,
        train_seconds=train_seconds,
        best_epoch=state.best_epoch,
        data_seconds=data_seconds,
        skipped=skipped,
        n_train=len(train),
        n_val=len(val),
        history=state.history,
        inherited=None if inherited is None else inherited.to_dict(),
        prune_reason=state.prune_reason,
        proxies=proxy_scores,
        checkpoint=(checkpoints.save_checkpoint(genome, model, optimizer, generator, state, train_seconds)
                    if keep_checkpoint and state.prune_reason is None else None),
    )
