"""``evolution``: the paper's (1, λ) evolution (§III.B, eq. 1–3), the default strategy.

The λ children of a generation are mutations of one parent, the best child of the last
generation: :func:`search_space.mutation.spawn_children`.
"""

from __future__ import annotations

from search_space.mutation import Offspring, distinct_children, spawn_children
from search_space.registry import Problem
from search_space.strategies.base import STRATEGIES, Admitting, Proposing, Strategy


class Evolution(Strategy):
    name = "evolution"
    title = "evolution (1, λ)"
    description = "the paper's (1, λ): mutations of the best child of the last generation"
    one_parent = True

    def admission(self, admitting: Admitting) -> list[Problem]:
        """Enough distinct mutations of the start genome, in the space and under each threshold."""
        a = admitting
        everywhere = distinct_children(a.start, a.space, mutation=a.mutation)
        if everywhere < a.children:
            return [(("children",), f"{a.children} children per generation, but the start genome "
                     f"{a.start.canonical()} has only {everywhere} distinct mutations in this search space")]
        problems: list[Problem] = []
        for i, (multiplier, threshold) in enumerate(a.thresholds):
            fits = distinct_children(a.start, a.space, threshold, mutation=a.mutation)
            if fits < a.children:
                problems.append((("flops_multipliers", i),
                                 f"multiplier {multiplier}: only {fits} distinct mutations of the start genome "
                                 f"{a.start.canonical()} fit under its threshold of {threshold:,} flops "
                                 f"({a.children} children asked for)"))
        return problems

    def propose(self, proposing: Proposing) -> Offspring:
        p = proposing
        return spawn_children(p.parent, p.space, p.children, p.flops_threshold, p.rng, mutation=p.mutation)


EVOLUTION = STRATEGIES.register(Evolution()).name
