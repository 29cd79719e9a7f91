"""A throwaway strategy, all in this one module: what adding a strategy takes (issue 21, part 1).

``throwaway`` proposes uniform samples of the space named ``throwaway draw`` (so a test can
tell its children from ``random``'s); it has no parameters, and its children have no parent
to inherit from. :func:`registered` adds it to the registry for the length of a test.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from search_space.mutation import Offspring, Proposal, collect_children
from search_space.registry import Problem
from search_space.space import random_genome
from search_space.strategies import STRATEGIES, Admitting, Proposing, Strategy
from search_space.strategies.base import smallest_fits

NAME = "throwaway"
ACTION = "throwaway draw"


class Throwaway(Strategy):
    name = NAME
    title = "a throwaway strategy of a test"
    description = "a test's throwaway: uniform samples named 'throwaway draw'"
    inherits = False
    no_inherit_reason = "a throwaway draw has no parent"
    mutates = False

    def admission(self, admitting: Admitting) -> list[Problem]:
        return smallest_fits(admitting)

    def propose(self, proposing: Proposing) -> Offspring:
        p = proposing

        def draw() -> Proposal:
            return Proposal(random_genome(p.rng, p.space), ACTION)

        return collect_children(draw, p.children, p.limits, 10_000 * p.children, "throwaway draws",
                                p.history.seen())


@contextmanager
def registered() -> Iterator[Throwaway]:
    """``throwaway`` registered (last) while the block runs, removed after."""
    strategy = STRATEGIES.register(Throwaway())
    try:
        yield strategy
    finally:
        STRATEGIES.unregister(NAME)
