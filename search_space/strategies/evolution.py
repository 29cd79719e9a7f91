"""``evolution``: the paper's (1, λ) evolution (§III.B, eq. 1–3), the default strategy.

The λ children of a generation are mutations of one parent, the best child of the last
generation: :func:`search_space.mutation.spawn_children`.
"""

from __future__ import annotations

from search_space.constraints import CONSTRAINTS, LATENCY, Figures, Limits
from search_space.genome import Genome
from search_space.mutation import Offspring, mutation_children, spawn_children
from search_space.registry import Problem
from search_space.strategies.base import STRATEGIES, Admitting, Proposing, Strategy, memory_problems


class Evolution(Strategy):
    name = "evolution"
    title = "evolution (1, λ)"
    description = "the paper's (1, λ): mutations of the best child of the last generation"
    one_parent = True

    def admission(self, admitting: Admitting) -> list[Problem]:
        """Enough distinct mutations of the start genome, in the space, under each threshold and within every
        memory constraint.

        A run short under its threshold is a problem of its multiplier; one short only once a memory
        constraint is counted too is a problem of ``constraints``, naming the first constraint (in order)
        that leaves too few. A memory not even the smallest network of the space fits is said as such
        (:func:`~search_space.strategies.base.memory_problems`).
        """
        a = admitting
        children = mutation_children(a.start, a.space, a.mutation)
        if len(children) < a.children:
            return [(("children",), f"{a.children} children per generation, but the start genome "
                     f"{a.start.canonical()} has only {len(children)} distinct mutations in this search space")]
        smallest = memory_problems(a)  # not even the smallest network fits: no mutation can
        figures = {child: Figures(child, a.runs[0][1].precision) for child in children} if a.runs else {}
        problems: list[Problem] = []
        for i, (multiplier, limits) in enumerate(a.runs):
            fitting = [c for c in children if limits.check(LATENCY, figures[c]) is None]
            if len(fitting) < a.children:
                problems.append((("flops_multipliers", i),
                                 f"multiplier {multiplier}: only {len(fitting)} distinct mutations of the start "
                                 f"genome {a.start.canonical()} fit under its threshold of "
                                 f"{limits.flops_threshold:,} flops ({a.children} children asked for)"))
                continue
            problem = None if smallest else _memory_shortfall(a, multiplier, limits, fitting, figures)
            if problem is not None:
                problems.append(problem)
        return problems + smallest

    def propose(self, proposing: Proposing) -> Offspring:
        p = proposing
        return spawn_children(p.parent, p.space, p.children, p.limits, p.rng, mutation=p.mutation)


def _memory_shortfall(a: Admitting, multiplier: float, limits: Limits, fitting: list[Genome],
                      figures: dict[Genome, Figures]) -> Problem | None:
    """The first memory constraint after which too few of ``fitting`` (the mutations under the threshold) remain.

    ``figures`` are shared by every run, so each child's arena is predicted once.
    """
    for name in limits.constraints:
        if name == LATENCY:
            continue
        fitting = [c for c in fitting if limits.check(name, figures[c]) is None]
        if len(fitting) < a.children:
            within = CONSTRAINTS.get(name).within(CONSTRAINTS.get(name).limit(limits), limits.precision)
            return (("constraints",), f"{name}: multiplier {multiplier}: only {len(fitting)} distinct mutations of "
                    f"the start genome {a.start.canonical()} under its threshold {within} ({a.children} children "
                    "asked for)")
    return None


EVOLUTION = STRATEGIES.register(Evolution()).name
