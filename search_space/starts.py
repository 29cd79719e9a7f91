"""Where a run's search starts: the first parent (evolution) or first population (aging, nsga2) it grows from.

A search names one :class:`Start` of :data:`STARTS` (the first, ``minimal``, is the default;
see :mod:`search_space.registry`):

- ``minimal``: the paper's, the smallest network of the space
  (:func:`search_space.space.minimal_parent`), whatever the run's threshold;
- ``sampled``: the first parent, or population, drawn among the feasible networks near the run's
  threshold, so a run with a large budget does not spend its first generations growing.

Independently of it, a search with ``warm_start`` starts from the team's best trained candidates
on the same dataset instead, where it has any that meet the run's constraints (the planner's
:mod:`core.planner.starts`); where it found some, they win over ``start``.

**The band.** A sampled start draws :func:`~search_space.space.random_genome` samples of the space
(:func:`near_threshold`) and keeps the distinct ones that meet every constraint of the run's
:class:`~search_space.constraints.Limits` with at least :data:`SAMPLED_BAND` of its Flops threshold
(``[0.5 × threshold, threshold]``), in the order drawn, until it has as many as it needs or has
drawn :data:`SAMPLED_START_DRAWS` genomes. When the band holds too few of the draws (a small
threshold, which few uniform draws fit), the band widens down to whatever was drawn: the rest
are the feasible draws below it with the most Flops, the nearest to the threshold first. Fewer
feasible draws than needed in all is a shortfall the caller reports (admission refuses the search
with it).

An evolution run's sampled parent is drawn once, from :func:`start_rng` of the search's seed and
the run's multiplier (:func:`sampled_parent`), so admission judges the very parent the run grows
from. A population strategy's initial generations draw theirs from each generation's own RNG.
"""

from __future__ import annotations

import math
import random
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from functools import lru_cache

from search_space.constraints import Limits
from search_space.cost import genome_flops
from search_space.genome import Genome, genome_hash
from search_space.registry import Registry
from search_space.space import SearchSpace, random_genome


@dataclass(frozen=True, slots=True)
class Start:
    name: str
    description: str
    """What it is, as the API documents it."""


STARTS: Registry[Start] = Registry("start")
MINIMAL = STARTS.register(Start(
    "minimal", "the paper's: the first parent is the smallest network of the space")).name
SAMPLED = STARTS.register(Start(
    "sampled", "the first parent, or initial population, is drawn among feasible networks with at least half the "
    "run's Flops threshold; not with strategy random")).name

SAMPLED_BAND = 0.5
"""A sampled start's networks have at least this share of the run's Flops threshold (and at most all of it)."""

SAMPLED_START_DRAWS = 20_000
"""At most this many :func:`~search_space.space.random_genome` draws for one sampled start (about 1.5 s of drawing
and counting, reached only under a threshold few networks fit).

Measured over 20,000 draws of the default space (seed 0, STM32F746G-DISCO's 13.4 MFlops at x1), the share in the
band: 0.095 % at x0.25 (about one draw in 1,050), 0.99 % at x0.5, 5.6 % at x1, 16 % at x2, 26 % at x4. A parent
at x0.25 takes about 1,000 draws; 16 networks there exhaust the draws and the band widens for the last of them.
"""


def band_floor(flops_threshold: int) -> int:
    """The fewest Flops a network of the band has: :data:`SAMPLED_BAND` of the threshold, rounded up."""
    return math.ceil(SAMPLED_BAND * flops_threshold)


@dataclass(frozen=True, slots=True)
class NearThreshold:
    """What :func:`near_threshold` found: feasible networks, those of the band first."""

    networks: tuple[tuple[Genome, int], ...]
    """Each network and its Flops: the band's in the order drawn, then the widened band's, the most Flops first."""
    in_band: int
    """How many of ``networks`` are in the band."""
    draws: int
    """How many genomes were drawn."""

    def shortfall(self, count: int, limits: Limits) -> str:
        """``found 3 of 16 networks under 3350000 flops ... in 20,000 random draws of the space``."""
        return (f"found {len(self.networks)} of {count} networks {limits.wanted()} in {self.draws:,} random draws of "
                "the space")


def _in(seen: AbstractSet[str], key: str) -> bool:
    return bool(seen) and (key in seen or genome_hash(key) in seen)


def near_threshold(space: SearchSpace, limits: Limits, count: int, rng: random.Random,
                   seen: AbstractSet[str] = frozenset(), max_draws: int = SAMPLED_START_DRAWS) -> NearThreshold:
    """Up to ``count`` distinct feasible networks of ``space`` near the threshold of ``limits`` (see the module's
    band), drawn with ``rng``; none in ``seen`` (canonical strings or hashes). Fewer when the draws held fewer.

    The Flops of every draw are counted; memory constraints are judged only for a draw under the threshold that
    may be kept (the band's at once, the rest when the band falls short).
    """
    if count < 1:
        raise ValueError(f"count: must be at least 1 (got {count})")
    floor = band_floor(limits.flops_threshold)
    band: list[tuple[Genome, int]] = []
    below: list[tuple[int, int, Genome]] = []  # (-flops, draw, genome): the widened band, nearest first
    drawn: set[str] = set()
    draws = 0
    while len(band) < count and draws < max_draws:
        draws += 1
        genome = random_genome(rng, space)
        key = genome.canonical()
        if key in drawn or _in(seen, key):
            continue
        drawn.add(key)
        flops = genome_flops(genome)
        if flops > limits.flops_threshold:
            continue
        if flops < floor:
            below.append((-flops, draws, genome))
        elif limits.violation(genome, flops) is None:
            band.append((genome, flops))
    networks = list(band)
    for negative, _, genome in sorted(below):
        if len(networks) >= count:
            break
        if limits.violation(genome, -negative) is None:
            networks.append((genome, -negative))
    return NearThreshold(tuple(networks), len(band), draws)


def start_rng(seed: int, multiplier: float) -> random.Random:
    """The RNG of a run's sampled start, reproducible from the search's seed and the run's multiplier."""
    return random.Random(f"affnas/{seed}/{multiplier!r}/start")


@lru_cache(maxsize=256)
def sampled_parent(space: SearchSpace, limits: Limits, seed: int, multiplier: float) -> Genome | None:
    """An evolution run's sampled first parent: the first network :func:`near_threshold` finds with
    :func:`start_rng`; ``None`` when no draw is feasible. Remembered, as admission and the run's start ask alike."""
    found = near_threshold(space, limits, 1, start_rng(seed, multiplier))
    return found.networks[0][0] if found.networks else None
