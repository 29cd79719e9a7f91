"""The worker's training step with glibc's default allocator against the worker's setting (freed memory kept).

Each round starts two ``affnas bench-train`` processes at the same time, one pinned to each
core: one with ``AFFNAS_WORKER_KEEP_FREED_MEMORY=false`` (glibc's defaults), one with the
worker's setting (``worker.allocator``). The cores swap every round. Running the pair
side by side means a busy host slows both alike, which timing them one after the other
on this shared host does not. For each process it records throughput per second of CPU
time (from ``bench-train``), and the system time and minor page faults the kernel
reports for it (``os.wait4``). The start-up (imports, model build) is in the kernel's
figures of both sides alike.

    .venv/bin/python benchmarks/bench_malloc.py [--rounds 6] [--seconds 6] [--batch 32] [GENOME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
AFFNAS = Path(sys.executable).with_name("affnas")
GENOMES = (
    "i32_h4/e214_k3_s2_r6_f8/e27_k3_s1_hs_f8/e83_k3_s2_r6_f8/e83_k3_s1_r6_f8",
    "i48_h16/e16_k3_s2_r6_f16/e64_k5_s1_r6_f16/e64_k5_s2_r6_f24/e96_k5_s2_hs_f32",
    "i46_h10/e10_k2_s2_hs_f20/e34_k4_s1_hs_f24/e26_k6_s2_r6_f40",
)
"""The demo's ×1 network (a 214-channel expansion at 32×32), the acceptance test's 4-block network, and the
CONTRACT §1 example."""


def _start(genome_file: str, keep: bool, core: int, seconds: float, batch: int) -> subprocess.Popen[str]:
    env = {**os.environ, "AFFNAS_WORKER_KEEP_FREED_MEMORY": "true" if keep else "false"}
    cmd = ["taskset", "-c", str(core), str(AFFNAS), "bench-train", genome_file, "--seconds", str(seconds),
           "--threads", "1", "--batch", str(batch)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)


def _finish(proc: subprocess.Popen[str]) -> dict[str, float]:
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.stdout is not None and proc.stderr is not None
    out, err = proc.stdout.read(), proc.stderr.read()
    if proc.returncode != 0:
        raise SystemExit(f"bench-train failed ({proc.returncode}): {err[-2000:]}")
    result = json.loads(out)
    return {"images_per_cpu_s": float(result["images_per_cpu_s"]), "images_per_s": float(result["images_per_s"]),
            "sys_s": usage.ru_stime, "user_s": usage.ru_utime, "minor_faults": float(usage.ru_minflt)}


def measure(genome: str, rounds: int, seconds: float, batch: int) -> dict[str, Any]:
    from search_space.genome import Genome

    with tempfile.TemporaryDirectory() as tmp:
        genome_file = str(Path(tmp) / "genome.json")
        Path(genome_file).write_text(json.dumps(Genome.from_canonical(genome).to_dict()))
        sides: dict[str, list[dict[str, float]]] = {"default": [], "kept": []}
        for r in range(rounds):
            kept_core = r % 2
            default = _start(genome_file, False, 1 - kept_core, seconds, batch)
            kept = _start(genome_file, True, kept_core, seconds, batch)
            sides["default"].append(_finish(default))
            sides["kept"].append(_finish(kept))
    pairs = zip(sides["default"], sides["kept"], strict=True)
    ratios = [k["images_per_cpu_s"] / d["images_per_cpu_s"] for d, k in pairs]
    summary: dict[str, Any] = {"genome": genome, "rounds": rounds, "seconds": seconds, "batch": batch}
    for side, runs in sides.items():
        summary[side] = {key: statistics.median(run[key] for run in runs) for key in runs[0]}
    summary["kept_over_default_images_per_cpu_s"] = {"median": statistics.median(ratios), "min": min(ratios),
                                                     "max": max(ratios)}
    return summary


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("genomes", nargs="*", default=list(GENOMES), help="canonical genomes (default: three)")
    p.add_argument("--rounds", type=int, default=6)
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--batch", type=int, default=32)
    args = p.parse_args()
    if (os.cpu_count() or 1) < 2:
        raise SystemExit("this benchmark runs its two sides on two cores at once; this host has one")
    sys.path.insert(0, str(ROOT))
    print(f"affnas bench-train, 1 thread, batch {args.batch}, {args.seconds:g} s each, {args.rounds} rounds of "
          "a glibc-default process and a kept-memory process side by side on the two cores (cores swap each round)")
    for genome in args.genomes:
        s = measure(genome, args.rounds, args.seconds, args.batch)
        d, k, ratio = s["default"], s["kept"], s["kept_over_default_images_per_cpu_s"]
        print(f"\n{genome}")
        print(f"  glibc defaults: {d['images_per_cpu_s']:.0f} images/CPU s, system {d['sys_s']:.2f} s of "
              f"{d['sys_s'] + d['user_s']:.2f} s CPU, {d['minor_faults']:.0f} minor faults (medians)")
        print(f"  freed kept:     {k['images_per_cpu_s']:.0f} images/CPU s, system {k['sys_s']:.2f} s of "
              f"{k['sys_s'] + k['user_s']:.2f} s CPU, {k['minor_faults']:.0f} minor faults (medians)")
        print(f"  kept / default images per CPU second: median {ratio['median']:.2f} "
              f"(min {ratio['min']:.2f}, max {ratio['max']:.2f} over {s['rounds']} rounds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
