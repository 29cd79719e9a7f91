"""The predictor's features of a genome (search_space.features): fixed length, named, counted by hand."""

from __future__ import annotations

import math
import random

import pytest

from search_space.cost import genome_cost
from search_space.features import FEATURE_NAMES, genome_features, named_features
from search_space.space import SearchSpace, minimal_parent, random_genome
from testkit.genomes import HAND


def test_the_hand_genomes_features_are_counted_by_hand() -> None:
    cost = genome_cost(HAND)
    features = named_features(HAND)
    assert features == {
        "input_size_px": 8.0, "head_filters": 4.0, "blocks": 3.0, "stride2_blocks": 2.0, "residual_blocks": 1.0,
        "blocks_at_half_resolution": 2.0, "hard_swish_share": pytest.approx(1 / 3),
        "mean_kernel_size": pytest.approx(8 / 3), "max_kernel_size": 3.0,
        "mean_filters": pytest.approx(28 / 3), "max_filters": 12.0, "low_tap_filters": 8.0, "high_filters": 12.0,
        "mean_expand_filters": 16.0, "max_expand_filters": 32.0,
        "mean_expansion_ratio": pytest.approx((8 / 3 + 32 / 8 + 8 / 8) / 3),
        "mask_size_px": 4.0, "high_size_px": 2.0,
        "log10_flops": pytest.approx(math.log10(cost.flops)), "log10_params": pytest.approx(math.log10(cost.params)),
        "log10_peak_ram_bytes": pytest.approx(math.log10(cost.peak_ram_bytes)),
    }


def test_every_genome_gives_one_float_per_name_whatever_its_depth() -> None:
    space = SearchSpace()
    rng = random.Random(4)
    genomes = [minimal_parent(space), HAND, *(random_genome(rng, space) for _ in range(20))]
    assert len({len(g.blocks) for g in genomes}) > 2  # depths differ
    for genome in genomes:
        vector = genome_features(genome)
        assert len(vector) == len(FEATURE_NAMES) and all(isinstance(v, float) and math.isfinite(v) for v in vector)
        assert vector == genome_features(genome, genome_cost(genome))  # the counted cost gives the same vector


def test_the_names_are_distinct_and_larger_networks_count_more() -> None:
    assert len(set(FEATURE_NAMES)) == len(FEATURE_NAMES)
    small = minimal_parent(SearchSpace())
    wider = small.replace(input_size=small.input_size + 16)
    before, after = named_features(small), named_features(wider)
    assert after["log10_flops"] > before["log10_flops"] and after["input_size_px"] == before["input_size_px"] + 16
    assert after["log10_params"] == before["log10_params"]  # the input size adds no weight
