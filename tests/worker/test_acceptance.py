"""Acceptance of the worker: a small genome trained on ``synthetic`` beats the majority-class baseline on grasp."""

import numpy as np
import pytest

from core.datasets.catalog import DatasetSpec
from core.recipe import Recipe
from search_space.genome import Genome
from search_space.space import in_search_space
from worker.datasets import load_splits
from worker.metrics import confusion_matrix, per_class_accuracy
from worker.training import evaluate

SMALL_GENOME = {
    "input_size": 48,
    "head_filters": 16,
    "blocks": [
        {"expand_filters": 16, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 16},
        {"expand_filters": 64, "kernel_size": 5, "stride": 1, "activation": "relu6", "filters": 16},
        {"expand_filters": 64, "kernel_size": 5, "stride": 2, "activation": "relu6", "filters": 24},
        {"expand_filters": 96, "kernel_size": 5, "stride": 2, "activation": "hard_swish", "filters": 32},
    ],
}


@pytest.mark.slow
def test_trained_genome_beats_the_majority_class_on_grasp(tmp_path):
    genome = Genome.from_dict(SMALL_GENOME)
    assert in_search_space(genome)
    spec = DatasetSpec("synthetic", "synthetic")  # the default: 3000 images
    recipe = Recipe(epochs=10, batch_size=32)
    splits = load_splits(spec, genome.input_size, cache_dir=tmp_path, seed=recipe.seed)
    val = np.asarray(splits.val.masks)
    majority = int(np.bincount(val.ravel(), minlength=3).argmax())
    baseline = per_class_accuracy(confusion_matrix(val, np.full_like(val, majority)))
    assert baseline["grasp"] == 0.0

    result = evaluate(genome, spec, recipe, cache_dir=tmp_path)
    print(f"baseline {baseline}; trained {result.model_dump()}")
    assert (result.val_accuracy.grasp or 0.0) >= baseline["grasp"] + 0.25
    assert (result.val_accuracy.mean or 0.0) >= baseline["mean"] + 0.25
