"""`affnas describe GENOME.json`: the genome's cost on the board, as one JSON object."""

from __future__ import annotations

import argparse
import json
from typing import Any

from affnas.inputs import load_genome_file
from search_space.cost import genome_cost
from search_space.devices import DeviceProfile, get_device
from search_space.genome import Genome
from search_space.space import DEFAULT_SPACE, SearchSpace, in_search_space


def describe_genome(
    genome: Genome, device: DeviceProfile | None = None, space: SearchSpace = DEFAULT_SPACE
) -> dict[str, Any]:
    device = device or get_device("stm32f746g-disco")
    cost = genome_cost(genome)
    return {
        "flops": cost.flops,
        "params": cost.params,
        "predicted_latency_s": device.predicted_latency_s(cost.flops),
        "flash_bytes": cost.flash_bytes,
        "peak_ram_bytes": cost.peak_ram_bytes,
        "fits_internal_memory": device.fits(cost),
        "mask_size": cost.mask_size,
        "canonical": genome.canonical(),
        "hash": genome.hash(),
        "in_search_space": in_search_space(genome, space),
        "device": device.name,
    }


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser("describe", help="print a genome's Flops, params, latency and memory")
    p.add_argument("genome", metavar="GENOME.json", help="a genome JSON file (CONTRACT §1)")
    p.add_argument("--device", default="stm32f746g-disco", help="device profile (default: %(default)s)")
    p.set_defaults(handler=run_describe)


def run_describe(args: argparse.Namespace) -> int:
    from affnas.errors import CommandError

    genome = load_genome_file(args.genome)
    try:
        device = get_device(args.device)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    print(json.dumps(describe_genome(genome, device)))
    return 0
