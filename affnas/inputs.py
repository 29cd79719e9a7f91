"""Reading command-line inputs (genome files) into validated values."""

from __future__ import annotations

import json
from pathlib import Path

from affnas.errors import CommandError
from search_space.genome import Genome, GenomeError


def load_genome_file(path: str | Path) -> Genome:
    """Read and validate a genome JSON file; every failure is a :class:`CommandError` naming the cause."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CommandError(f"{p}: no such genome file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CommandError(f"{p}: cannot read genome file ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CommandError(f"{p}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise CommandError(f"{p}: not a genome (JSON nested too deeply)") from None
    try:
        return Genome.from_dict(data)
    except GenomeError as exc:
        raise CommandError(f"{p}: invalid genome: {exc}") from None
