"""``random``: uniform samples of the space under the threshold, the baseline every NAS method should beat.

:func:`random_children` tries at most :data:`RANDOM_ATTEMPTS_PER_CHILD` draws per child by
default: uniform draws of the default space rarely fit a small threshold (measured over
20,000 draws: 0.115 % fit 0.25 x 13.4 MFlops, about 870 draws per child; 1.1 % fit x0.5,
6.7 % x1, 23 % x2, 63 % x6), so the 50 per child of ``spawn_children`` would fail.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Set as AbstractSet

from search_space.constraints import Limits
from search_space.mutation import ChildGenerationError, Offspring, Proposal, collect_children
from search_space.registry import Problem
from search_space.space import SearchSpace, random_genome
from search_space.strategies.base import STRATEGIES, Admitting, Proposing, Strategy, smallest_fits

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


def random_children(
    space: SearchSpace,
    n_children: int,
    limits: Limits,
    rng: random.Random,
    seen: AbstractSet[str] = frozenset(),
    max_attempts: int | None = None,
) -> Offspring:
    """``n_children`` distinct uniform samples of ``space`` within every constraint of ``limits``.

    Each attempt is one :func:`~search_space.space.random_genome` draw; draws that break a
    constraint are recorded once and redrawn, draws in ``seen`` (canonical string or hash) or
    already drawn are redrawn unrecorded. Children have ``action`` ``"random sample"`` and no parent.
    After ``max_attempts`` draws (default ``RANDOM_ATTEMPTS_PER_CHILD * n_children``, at most
    :data:`RANDOM_ATTEMPTS_PER_GENERATION`)
    without enough children, ``ChildGenerationError``.
    """
    limit = (max_attempts if max_attempts is not None
             else min(RANDOM_ATTEMPTS_PER_CHILD * n_children, RANDOM_ATTEMPTS_PER_GENERATION))

    def propose() -> Proposal:
        return Proposal(random_genome(rng, space), RANDOM_SAMPLE_ACTION)

    return collect_children(propose, n_children, limits, limit, "random samples of the space", seen)


def sample_generation(proposing: Proposing) -> Offspring:
    """:func:`random_children` of a run, its rejected draws counted (``attempts``), not recorded one by one.

    Under a small threshold most uniform draws of the space are over it (about 870 per child
    at ×0.25 of 13.4 MFlops): they are not mutations of anything worth a row each. Genomes
    the run already holds are not proposed again.
    """
    p = proposing
    try:
        offspring = random_children(p.space, p.children, p.limits, p.rng, seen=p.history.seen())
    except ChildGenerationError as exc:
        raise ChildGenerationError(str(exc), exc.children, (), exc.attempts) from None
    return dataclasses.replace(offspring, rejected=())


class RandomSampling(Strategy):
    name = "random"
    title = "random sampling"
    description = "uniform samples of the space within the constraints: the baseline"
    inherits = False
    no_inherit_reason = "a random sample has no parent to inherit from"
    mutates = False
    has_start = False
    no_start_reason = ("random samples the whole space at every generation: it has no first parent or population to "
                       "start from (aging starts from a population)")

    def admission(self, admitting: Admitting) -> list[Problem]:
        return smallest_fits(admitting)

    def propose(self, proposing: Proposing) -> Offspring:
        return sample_generation(proposing)


RANDOM = STRATEGIES.register(RandomSampling()).name
