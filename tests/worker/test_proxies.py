"""The zero-cost proxies (synflow, naswot) of an untrained network: deterministic, finite, telling networks apart,
cheap; a failing proxy is null and logged; the training is the same with them; a child's job scores them."""

from __future__ import annotations

import logging
import math
import random

import numpy as np
import pytest
import torch

from core.datasets.catalog import DatasetSpec
from core.jobs import Job, JobKind, TrainingTask
from core.recipe import Recipe
from search_space.cost import genome_flops
from search_space.devices import flops_threshold
from search_space.genome import Genome
from search_space.space import DEFAULT_SPACE, random_genome
from tests.worker.fixtures import TINY_GENOME
from worker import proxies
from worker.datasets import SplitArrays
from worker.trainer import TorchTrainer
from worker.training import TensorData, evaluate

SMALL = DatasetSpec("syn-small", "synthetic", options={"n_images": 120})
PROXY_BUDGET_S = 2.0
"""Per proxy on a default-space network at ×1 of the base Flops, one thread, on a shared machine (a few hundred
ms measured; the budget leaves room for a loaded host)."""


def split_of(genome: Genome, n: int = 40, seed: int = 0) -> TensorData:
    s, m = genome.input_size, -(-genome.input_size // 2)
    rng = np.random.default_rng(seed)
    return TensorData(SplitArrays(rng.integers(0, 256, (n, s, s, 3), dtype=np.uint8),
                                  rng.integers(0, 3, (n, m, m), dtype=np.uint8)))


def default_space_genome(multiplier: float = 1.0, seed: int = 0) -> Genome:
    """A uniform draw of the default space within ×``multiplier`` of the base Flops."""
    rng = random.Random(seed)
    while True:
        genome = random_genome(rng, DEFAULT_SPACE)
        if genome_flops(genome) <= flops_threshold(multiplier):
            return genome


def test_the_scores_are_deterministic_and_finite():
    genome = Genome.from_dict(TINY_GENOME)
    data = split_of(genome)
    first, again = proxies.score_proxies(genome, data, seed=3), proxies.score_proxies(genome, data, seed=3)
    assert set(first) == {"synflow", "naswot"} and first == again
    assert all(v is not None and math.isfinite(v) and v > 0 for v in first.values())
    other_seed = proxies.score_proxies(genome, data, seed=4)
    assert other_seed["synflow"] != first["synflow"]  # the seed's initial weights are scored


def test_different_networks_score_differently():
    genomes = [Genome.from_dict(TINY_GENOME), default_space_genome(seed=1), default_space_genome(seed=2)]
    scores = [proxies.score_proxies(g, split_of(g), seed=0) for g in genomes]
    for name in proxies.PROXIES:
        assert len({s[name] for s in scores}) == len(genomes), name


def test_each_proxy_takes_little_time_on_a_default_space_network():
    torch.set_num_threads(1)
    genome = default_space_genome()
    data = split_of(genome, n=proxies.PROXY_BATCH)
    proxies.timed_scores(genome, data, 0)  # warm-up (first-call allocations)
    scores, ms = proxies.timed_scores(genome, data, 0)
    assert None not in scores.values()
    assert all(v < PROXY_BUDGET_S * 1e3 for v in ms.values()), ms


def test_synflow_of_a_wider_network_is_larger():
    narrow = Genome.from_dict(TINY_GENOME)
    wide = narrow.replace(blocks=tuple(b.__class__(**{**b.to_dict(), "expand_filters": 4 * b.expand_filters})
                                       for b in narrow.blocks))
    assert proxies.synflow(proxies.initial_network(wide, 0), wide.input_size) > \
        proxies.synflow(proxies.initial_network(narrow, 0), narrow.input_size)


def test_naswot_of_images_sharing_a_code_is_an_error():
    genome = Genome.from_dict(TINY_GENOME)
    same = torch.zeros(4, 3, genome.input_size, genome.input_size)
    with pytest.raises(proxies.ProxyError, match="singular"):
        proxies.naswot(proxies.initial_network(genome, 0), same)


def test_a_failing_proxy_is_null_and_logged_and_the_other_is_scored(monkeypatch, caplog):
    def broken(genome, train, seed):
        raise RuntimeError("injected")

    monkeypatch.setitem(proxies.PROXIES, "naswot", broken)
    genome = Genome.from_dict(TINY_GENOME)
    with caplog.at_level(logging.INFO, logger="worker.proxies"):
        scores = proxies.score_proxies(genome, split_of(genome), seed=0)
    assert scores["naswot"] is None and scores["synflow"] is not None
    assert "proxy naswot of" in caplog.text and "RuntimeError: injected" in caplog.text
    assert "proxy synflow of" in caplog.text and " ms" in caplog.text


def test_scoring_leaves_the_global_random_state_and_the_training_unchanged(tmp_path):
    genome = Genome.from_dict(TINY_GENOME)
    torch.manual_seed(11)
    state = torch.random.get_rng_state()
    proxies.score_proxies(genome, split_of(genome), seed=0)
    assert torch.equal(torch.random.get_rng_state(), state)
    recipe = Recipe(epochs=1, batch_size=16, seed=2)
    plain = evaluate(genome, SMALL, recipe, cache_dir=tmp_path)
    scored = evaluate(genome, SMALL, recipe, cache_dir=tmp_path, proxies=True)
    assert plain.proxies is None and scored.proxies is not None and None not in scored.proxies.values()
    assert scored.history == plain.history and scored.val_accuracy == plain.val_accuracy


def test_a_childs_training_job_scores_its_proxies(tmp_path):
    genome = Genome.from_dict(TINY_GENOME)
    recipe = Recipe(epochs=1, batch_size=16)
    task = TrainingTask(job=Job(JobKind.TRAIN, 1, "train-1"), search_id=1, run_id=1, genome=genome, dataset=SMALL,
                        recipe=recipe)
    result = TorchTrainer(cache_dir=tmp_path, threads=1).train_child(task, lambda *progress: None,
                                                                     lambda: False)
    assert result.proxies is not None and set(result.proxies) == {"synflow", "naswot"}
    assert None not in result.proxies.values()
