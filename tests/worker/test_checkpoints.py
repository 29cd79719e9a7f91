"""A halving child goes on from its checkpoint as if it never stopped; an inheriting child starts from its parent."""

from __future__ import annotations

import dataclasses
import io

import pytest
import torch

from core.datasets.catalog import DatasetSpec
from core.jobs import ParentWeights
from core.recipe import Recipe
from search_space.build import build_model
from search_space.genome import Genome
from tests.worker.fixtures import TINY_GENOME
from worker import checkpoints
from worker.training import evaluate

SMALL = DatasetSpec("syn-small", "synthetic", options={"n_images": 120})
RECIPE = Recipe(epochs=4, batch_size=16, patience=4, seed=3)


def _weights(content: bytes) -> dict[str, torch.Tensor]:
    return torch.load(io.BytesIO(content), weights_only=True)["model"]


def test_resuming_after_two_epochs_trains_as_four_epochs_at_once(tmp_path) -> None:
    genome = Genome.from_dict(TINY_GENOME)
    assert evaluate(genome, SMALL, RECIPE, cache_dir=tmp_path, epochs=1).checkpoint is None  # unless asked
    straight = evaluate(genome, SMALL, RECIPE, cache_dir=tmp_path, keep_checkpoint=True)
    first = evaluate(genome, SMALL, RECIPE, cache_dir=tmp_path, epochs=2, keep_checkpoint=True)
    assert first.epochs_run == 2 and first.checkpoint is not None
    resumed = evaluate(genome, SMALL, RECIPE, cache_dir=tmp_path, resume=first.checkpoint, keep_checkpoint=True)
    assert resumed.epochs_run == straight.epochs_run == 4
    assert [r.epoch for r in resumed.history] == [1, 2, 3, 4]
    assert [r.val_loss for r in resumed.history] == pytest.approx([r.val_loss for r in straight.history], rel=1e-4)
    assert resumed.penalty == pytest.approx(straight.penalty, abs=1e-6)
    assert resumed.train_seconds > first.train_seconds  # the seconds of every rung, summed
    assert straight.checkpoint is not None and resumed.checkpoint is not None
    for key, tensor in _weights(straight.checkpoint).items():
        assert torch.allclose(tensor.float(), _weights(resumed.checkpoint)[key].float(), atol=1e-4), key


def test_a_checkpoint_of_another_genome_is_refused(tmp_path) -> None:
    genome = Genome.from_dict(TINY_GENOME)
    first = evaluate(genome, SMALL, RECIPE, cache_dir=tmp_path, epochs=1, keep_checkpoint=True)
    assert first.checkpoint is not None
    other = genome.replace(head_filters=genome.head_filters + 4)
    with pytest.raises(ValueError, match="the checkpoint is of"):
        evaluate(other, SMALL, RECIPE, cache_dir=tmp_path, resume=first.checkpoint)


def test_a_child_inherits_every_tensor_whose_shape_the_mutation_left(tmp_path) -> None:
    parent = Genome.from_dict(TINY_GENOME)
    trained = evaluate(parent, SMALL, RECIPE, cache_dir=tmp_path, epochs=1, keep_checkpoint=True)
    assert trained.checkpoint is not None
    weights = ParentWeights(candidate_id=7, genome=parent, checkpoint=trained.checkpoint)

    same_shapes = parent.replace(input_size=parent.input_size + 2)  # nothing changes a tensor's shape
    model = build_model(same_shapes)
    record = checkpoints.inherit(model, same_shapes, parent, trained.checkpoint, 7)
    assert record.tensors == record.tensors_total and record.params == record.params_total
    assert record.fresh_layers == ()
    for key, tensor in _weights(trained.checkpoint).items():
        assert torch.equal(model.state_dict()[key], tensor), key

    last = len(parent.blocks) - 1
    wider = parent.replace(blocks=(*parent.blocks[:last],
                                   dataclasses.replace(parent.blocks[last], filters=parent.blocks[last].filters + 4)))
    model = build_model(wider)
    record = checkpoints.inherit(model, wider, parent, trained.checkpoint, 7)
    assert 0 < record.params < record.params_total
    assert f"blocks.{last}.project.0" in record.fresh_layers  # its projection's output changed
    assert f"blocks.{last}.depthwise.0" not in record.fresh_layers  # its depthwise convolution did not
    assert f"blocks.{last}.expand.0" not in record.fresh_layers
    assert torch.equal(model.state_dict()[f"blocks.{last}.depthwise.0.weight"],
                       _weights(trained.checkpoint)[f"blocks.{last}.depthwise.0.weight"])

    result = evaluate(wider, SMALL, RECIPE, cache_dir=tmp_path, epochs=1, parent=weights)
    assert result.inherited is not None and result.inherited["parent_candidate_id"] == 7
    assert result.inherited["params"] == record.params


def test_an_added_block_leaves_the_blocks_after_it_inherited(tmp_path) -> None:
    parent = Genome.from_dict(TINY_GENOME)
    trained = evaluate(parent, SMALL, RECIPE, cache_dir=tmp_path, epochs=1, keep_checkpoint=True)
    assert trained.checkpoint is not None
    new_block = dataclasses.replace(parent.blocks[0], stride=1, filters=parent.blocks[0].filters + 4)
    child = parent.replace(blocks=(parent.blocks[0], new_block, *parent.blocks[1:]))
    model = build_model(child)
    record = checkpoints.inherit(model, child, parent, trained.checkpoint, 1)
    assert "blocks.1.expand.0" in record.fresh_layers
    last_child, last_parent = len(child.blocks) - 1, len(parent.blocks) - 1
    assert torch.equal(model.state_dict()[f"blocks.{last_child}.project.0.weight"],
                       _weights(trained.checkpoint)[f"blocks.{last_parent}.project.0.weight"])
