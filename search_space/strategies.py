"""Search strategies as pure functions: which genomes a run trains next (no I/O, no torch).

A strategy turns a run's trained candidates into the next generation's children under
the run's Flops threshold. Every one of them returns an :class:`~search_space.mutation.Offspring`
and shares the rejection loop of :func:`~search_space.mutation.collect_children`: an
over-threshold genome is recorded once in ``rejected`` (reason ``REJECTED_OVER_THRESHOLD``)
and redrawn, a genome already drawn in the generation or listed in ``seen`` is redrawn
without being recorded, and too many attempts raise ``ChildGenerationError``.

- ``evolution``: the paper's (1, λ) evolution (§III.B, eq. 1–3): the λ children of a
  generation are mutations of one parent, the best child of the last generation. It is
  :func:`search_space.mutation.spawn_children` (the caller picks the parent).
- ``random``: uniform samples of the space (:func:`search_space.space.random_genome`) under
  the threshold, :func:`random_children`; the baseline every NAS method should beat.
- ``aging``: regularized ("aging") evolution, Real et al., *Regularized evolution for image
  classifier architecture search* (AAAI 2019), as µNAS and NNI use it: the population P is
  the most recent trained members (:func:`aging_population`: the oldest is removed as new
  ones arrive, however good it was); each child is a mutation of the winner of a tournament
  among S members drawn from it (:func:`tournament`, :func:`aging_children`).

Conventions:

- ``seen`` holds genomes' canonical strings (:meth:`Genome.canonical`) or their hashes
  (:meth:`Genome.hash`, 16 hex digits), as the candidates table stores both: a proposal is
  skipped when either is in it (the two forms cannot collide), so a caller may pass whichever
  column it selected, or a mix.
- A :class:`Member`'s ``penalty`` is lower-is-better; a tournament's ties go to the
  younger member (the higher ``order``), in the spirit of aging. A NaN penalty loses to
  every number.
- ``random_children`` tries at most :data:`RANDOM_ATTEMPTS_PER_CHILD` draws per child by
  default: uniform draws of the default space rarely fit a small threshold (measured over
  20,000 draws: 0.115 % fit 0.25 x 13.4 MFlops, about 870 draws per child; 1.1 % fit x0.5,
  6.7 % x1, 23 % x2, 63 % x6), so the 50 per child of ``spawn_children`` would fail.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Literal, get_args

from search_space.genome import Genome
from search_space.mutation import (
    MUTATIONS,
    MutationReach,
    Offspring,
    Proposal,
    _Mutator,
    collect_children,
)
from search_space.space import SearchSpace, random_genome

StrategyName = Literal["evolution", "random", "aging"]
STRATEGIES: tuple[StrategyName, ...] = get_args(StrategyName)
"""The strategies a search may name; ``evolution`` (the paper's) is the default."""
EVOLUTION: StrategyName = "evolution"
RANDOM: StrategyName = "random"
AGING: StrategyName = "aging"

RANDOM_SAMPLE_ACTION = "random sample"
"""The ``action`` of every child and rejected genome of :func:`random_children`."""

RANDOM_ATTEMPTS_PER_CHILD = 10_000
"""Default draws per child of :func:`random_children` (about 1 s of drawing and counting per child at most).

At 0.25 x 13.4 MFlops a draw fits with p ≈ 0.00115: 10,000 draws miss a single child with
probability ≈ (1 - p)^10000 ≈ 1e-5, and 8 children need ≈ 7,000 draws of the 80,000 allowed.
"""

RANDOM_ATTEMPTS_PER_GENERATION = 50_000
"""At most this many draws for one generation, whatever its size (about 5 s): a search's first generation is
proposed in the request that submits it, and that request's work stays bounded. A generation that needs more
(many children under a threshold very few networks fit) fails its run with the reason instead."""

AGING_ATTEMPTS_PER_CHILD = 50
"""Default mutations per child of :func:`aging_children`, as :func:`~search_space.mutation.spawn_children`."""


@dataclass(frozen=True, slots=True)
class Member:
    """A trained candidate of a run, as a strategy sees it."""

    id: int
    """Candidate id (opaque to the strategy; children name their parent by it)."""
    genome: Genome
    penalty: float
    """Lower is better."""
    order: int
    """When it was trained: a strictly increasing position in the run's history (older = smaller)."""


def random_children(
    space: SearchSpace,
    n_children: int,
    flops_threshold: int,
    rng: random.Random,
    seen: AbstractSet[str] = frozenset(),
    max_attempts: int | None = None,
) -> Offspring:
    """``n_children`` distinct uniform samples of ``space`` of at most ``flops_threshold`` Flops.

    Each attempt is one :func:`~search_space.space.random_genome` draw; over-threshold
    draws are recorded once and redrawn, draws in ``seen`` (canonical string or hash) or
    already drawn are redrawn unrecorded. Children have ``action`` ``"random sample"`` and no parent.
    After ``max_attempts`` draws (default ``RANDOM_ATTEMPTS_PER_CHILD * n_children``, at most
    :data:`RANDOM_ATTEMPTS_PER_GENERATION`)
    without enough children, ``ChildGenerationError``.
    """
    limit = (max_attempts if max_attempts is not None
             else min(RANDOM_ATTEMPTS_PER_CHILD * n_children, RANDOM_ATTEMPTS_PER_GENERATION))

    def propose() -> Proposal:
        return Proposal(random_genome(rng, space), RANDOM_SAMPLE_ACTION)

    return collect_children(propose, n_children, flops_threshold, limit, "random samples of the space", seen)


def aging_population(history: Sequence[Member], size: int) -> list[Member]:
    """Regularized evolution's population: the ``size`` most recent members by ``order``, oldest first.

    Everything older is removed, however good. ``ValueError`` when ``size`` is below 1 or
    two members share an ``order``.
    """
    if size < 1:
        raise ValueError(f"size: must be at least 1 (got {size})")
    ordered = sorted(history, key=lambda m: m.order)
    for older, newer in itertools.pairwise(ordered):
        if older.order == newer.order:
            raise ValueError(f"history: members {older.id} and {newer.id} share order {older.order}")
    return ordered[-size:]


def _rank(member: Member) -> tuple[float, int]:
    """Tournament key, smallest wins: the lowest penalty (NaN last), then the youngest."""
    penalty = math.inf if math.isnan(member.penalty) else member.penalty
    return (penalty, -member.order)


def tournament(population: Sequence[Member], sample_size: int, rng: random.Random) -> Member:
    """The best of ``sample_size`` distinct members drawn uniformly from ``population``.

    Best is the lowest penalty; ties go to the younger member (higher ``order``). When
    ``sample_size`` covers the population every member takes part and ``rng`` is not used.
    """
    if not population:
        raise ValueError("population: must hold at least one member")
    if sample_size < 1:
        raise ValueError(f"sample_size: must be at least 1 (got {sample_size})")
    sample = population if sample_size >= len(population) else rng.sample(list(population), sample_size)
    return min(sample, key=_rank)


def aging_children(
    population: Sequence[Member],
    sample_size: int,
    space: SearchSpace,
    n_children: int,
    flops_threshold: int,
    rng: random.Random,
    mutation: MutationReach = "step",
    seen: AbstractSet[str] = frozenset(),
    max_attempts: int | None = None,
) -> Offspring:
    """Regularized evolution's children: each a mutation of a fresh tournament's winner.

    Every attempt runs :func:`tournament` over ``population`` with ``sample_size``, then
    one :func:`~search_space.mutation.mutate` of the winner's genome with ``mutation``'s
    reach; each child and rejected genome names its parent in ``parent_id`` and the change
    in ``action`` (``blocks[2].filters 16->24``). Over-threshold and duplicate genomes are
    handled as in :func:`random_children` (a child equal to a population member is only
    avoided when it is in ``seen``). After ``max_attempts`` attempts (default
    ``AGING_ATTEMPTS_PER_CHILD * n_children``), ``ChildGenerationError``. A member outside
    ``space`` is a ``ValueError``, when it first wins a tournament.
    """
    if not population:
        raise ValueError("population: must hold at least one member")
    if sample_size < 1:
        raise ValueError(f"sample_size: must be at least 1 (got {sample_size})")
    if mutation not in MUTATIONS:
        raise ValueError(f"mutation: must be one of {', '.join(MUTATIONS)} (got {mutation!r})")
    limit = max_attempts if max_attempts is not None else AGING_ATTEMPTS_PER_CHILD * n_children
    mutators: dict[Genome, _Mutator] = {}

    def propose() -> Proposal:
        parent = tournament(population, sample_size, rng)
        mutator = mutators.get(parent.genome)
        if mutator is None:
            mutator = mutators[parent.genome] = _Mutator(parent.genome, space, mutation)
        m = mutator.draw(rng)
        return Proposal(m.child, m.action, parent.id)

    tries = f"mutations of tournament winners (population {len(population)}, sample {sample_size})"
    return collect_children(propose, n_children, flops_threshold, limit, tries, seen)
