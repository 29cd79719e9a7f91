"""The worker's allocator setting: freed activation memory is reused, not faulted in again on every step."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from worker import allocator

WIDE_GENOME = "i32_h4/e214_k3_s2_r6_f8/e27_k3_s1_hs_f8/e83_k3_s2_r6_f8"
"""A 214-channel expansion at 32x32: 28 MB activation tensors in a batch of 32, under the fixed 32 MiB threshold."""

FAULTS = """
import json, resource, sys
import torch
from search_space.build import build_model
from search_space.genome import Genome
from search_space.resolve import mask_size_for
from worker.allocator import keep_freed_memory
from worker.training import make_optimizer, make_train_step
problem = keep_freed_memory() if sys.argv[1] == "keep" else None
torch.set_num_threads(1)
genome = Genome.from_canonical(sys.argv[2])
model = build_model(genome)
step = make_train_step(model, make_optimizer(model, 1e-3))
x = torch.rand(32, 3, genome.input_size, genome.input_size).contiguous(memory_format=torch.channels_last)
y = torch.randint(0, 3, (32, mask_size_for(genome.input_size), mask_size_for(genome.input_size)))
for _ in range(3):  # the heap reaches its high-water mark
    step(x, y)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    step(x, y)
print(json.dumps({"problem": problem, "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before}))
"""


def _faults(mode: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-c", FAULTS, mode, WIDE_GENOME], capture_output=True, text=True, check=True)
    result: dict[str, object] = json.loads(out.stdout)
    return result


EXPANSION_PAGES = 32 * 214 * 32 * 32 * 4 // 4096
"""The 4 KiB pages of the batch's 214-channel expansion at 32x32 (28 MB, float32): 6,848."""


@pytest.mark.slow
def test_a_training_step_reuses_kept_memory():
    """Five steps of a wide network after three: with the worker's setting its activations are not faulted in anew.

    Measured with the setting: no faults in most runs, at most 1,400 a step. glibc's defaults
    gave 13,000 to 41,000 a step (50 to 160 MB) in most runs, but under 1,000 in some: their
    adaptive threshold sometimes keeps these blocks too, so only the kept side is bounded here
    (``benchmarks/bench_malloc.py`` compares the two).
    """
    kept = _faults("keep")
    assert kept["problem"] is None  # this host's C library is glibc
    assert isinstance(kept["faults"], int)
    assert kept["faults"] < 5 * EXPANSION_PAGES // 2  # under half of one expansion's pages a step


def test_configure_logs_what_it_did(caplog):
    caplog.set_level("INFO", logger="worker.allocator")
    allocator.configure(False)
    assert "glibc's defaults" in caplog.text
