"""A child's training checkpoint (to go on at the next rung) and weight inheritance from its parent.

A checkpoint is the bytes of ``torch.save`` of plain tensors and numbers: the network's
and the optimiser's state, the shuffling generator, the epochs trained so far with
their learning curve and best epoch, and the seconds spent. Resuming from one gives the
same training as never having stopped (the test shows it). The store keeps the bytes
(``candidate_checkpoints``); they are loaded with ``weights_only=True``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from core.results import EpochRecord
from search_space.genome import Genome
from search_space.inheritance import block_sources
from worker.training_state import FitState

FORMAT = 1


def save_checkpoint(genome: Genome, model: nn.Module, optimizer: torch.optim.Optimizer, generator: torch.Generator,
                    state: FitState, train_seconds: float) -> bytes:
    """The bytes of a checkpoint after ``state.epochs_run`` epochs."""
    payload = {
        "format": FORMAT,
        "genome": genome.canonical(),
        "model": model.state_dict(),
        "optimizer": optimizer.state_dict(),
        "generator": generator.get_state(),
        "epochs_run": state.epochs_run,
        "train_loss": state.train_loss,
        "best_loss": state.best_loss,
        "best_epoch": state.best_epoch,
        "best_confusion": None if state.best_confusion is None else torch.from_numpy(state.best_confusion.copy()),
        "history": [record.model_dump() for record in state.history],
        "train_seconds": train_seconds,
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return buffer.getvalue()


def _load(content: bytes) -> dict[str, Any]:
    payload = torch.load(io.BytesIO(content), weights_only=True)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"not an affnas checkpoint of format {FORMAT}")
    return payload


def resume(content: bytes, genome: Genome, model: nn.Module, optimizer: torch.optim.Optimizer,
           generator: torch.Generator) -> tuple[FitState, float]:
    """Load a checkpoint of ``genome`` into ``model``, ``optimizer`` and ``generator``; its state and seconds."""
    payload = _load(content)
    if payload["genome"] != genome.canonical():
        raise ValueError(f"the checkpoint is of {payload['genome']}, not of {genome.canonical()}")
    model.load_state_dict(payload["model"])
    optimizer.load_state_dict(payload["optimizer"])
    generator.set_state(payload["generator"])
    confusion = payload["best_confusion"]
    state = FitState(
        best_loss=float(payload["best_loss"]), best_epoch=int(payload["best_epoch"]),
        best_confusion=None if confusion is None else np.asarray(confusion.numpy()),
        epochs_run=int(payload["epochs_run"]), train_loss=float(payload["train_loss"]),
        history=[EpochRecord.model_validate(record) for record in payload["history"]],
    )
    return state, float(payload["train_seconds"])


@dataclass(frozen=True, slots=True)
class Inherited:
    """What a child took from its parent's trained weights (recorded on the candidate)."""

    parent_candidate_id: int
    tensors: int
    tensors_total: int
    params: int
    params_total: int
    fresh_layers: tuple[str, ...]
    """Layers (module paths) with at least one freshly initialised tensor."""

    def to_dict(self) -> dict[str, Any]:
        return {"parent_candidate_id": self.parent_candidate_id, "tensors": self.tensors,
                "tensors_total": self.tensors_total, "params": self.params, "params_total": self.params_total,
                "fresh_layers": list(self.fresh_layers)}


def _parent_key(key: str, sources: tuple[int | None, ...]) -> str | None:
    """The parent's state-dict key for the child's ``key`` (``blocks.<j>.…`` through :func:`block_sources`)."""
    if not key.startswith("blocks."):
        return key
    _, index, rest = key.split(".", 2)
    source = sources[int(index)]
    return None if source is None else f"blocks.{source}.{rest}"


def inherit(model: nn.Module, genome: Genome, parent_genome: Genome, parent_checkpoint: bytes,
            parent_candidate_id: int) -> Inherited:
    """Copy into ``model`` every tensor of the parent's trained network whose counterpart has the same shape.

    Counterparts are found by :func:`search_space.inheritance.block_sources`; the rest keep
    their fresh initialisation. Batch-norm statistics travel with their layer.
    """
    payload = _load(parent_checkpoint)
    if payload["genome"] != parent_genome.canonical():
        raise ValueError(f"the parent's checkpoint is of {payload['genome']}, not of {parent_genome.canonical()}")
    parent_state: dict[str, torch.Tensor] = payload["model"]
    sources = block_sources(parent_genome, genome)
    own = model.state_dict()
    taken: dict[str, torch.Tensor] = {}
    fresh: set[str] = set()
    for key, tensor in own.items():
        source_key = _parent_key(key, sources)
        source = parent_state.get(source_key) if source_key is not None else None
        if source is not None and source.shape == tensor.shape:
            taken[key] = source
        elif not key.endswith("num_batches_tracked"):
            fresh.add(key.rsplit(".", 1)[0])
    model.load_state_dict(taken, strict=False)
    params = dict(model.named_parameters())
    return Inherited(
        parent_candidate_id=parent_candidate_id, tensors=len(taken), tensors_total=len(own),
        params=sum(params[k].numel() for k in taken if k in params),
        params_total=sum(p.numel() for p in params.values()), fresh_layers=tuple(sorted(fresh)),
    )
