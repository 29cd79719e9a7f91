"""The fit benchmark's plan, what it counts of a run's rejections, and the dataset it trains on."""

from __future__ import annotations

from benchmarks import bench_fit as bench
from search_space.constraints import DEFAULT_CONSTRAINTS


def test_every_constraints_setting_of_a_seed_runs_side_by_side_and_every_seed_of_a_precision_before_the_next():
    assert bench.plan(2, ["int8"], ["default", "latency"]) == [
        (0, "int8", "default"), (0, "int8", "latency"), (1, "int8", "default"), (1, "int8", "latency")]
    assert bench.plan(2, ["int8", "fp32"], iter(["default"])) == [
        (0, "int8", "default"), (1, "int8", "default"), (0, "fp32", "default"), (1, "fp32", "default")]


def test_the_settings_compare_the_default_constraints_with_latency_alone():
    assert bench.SETTINGS == {"default": DEFAULT_CONSTRAINTS, "latency": ("latency",)}
    assert DEFAULT_CONSTRAINTS == ("latency", "sram", "flash")


def test_rejections_are_counted_by_the_constraint_their_reason_names():
    reasons = ["flops_over_threshold: 20000000 > 13400000 flops", None, "sram: 400,000 > 327,680 bytes (int8 arena)",
               "sram: 500,000 > 327,680 bytes (int8 arena)", "flash: 2,000,000 > 1,048,576 bytes (int8 .tflite)", ""]
    assert bench.rejected_by(reasons) == {"flash": 1, "latency": 1, "sram": 2}
    assert bench.rejected_by([None, None]) == {}
