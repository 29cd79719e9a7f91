"""Where a run's strategy starts: a population strategy's initial generations, and the admission of a start.

A strategy with a start (:attr:`~search_space.strategies.base.Strategy.has_start`) grows from a first parent
(``evolution``: the planner passes it as generation 1's :attr:`Proposing.parent`) or from an initial population
(``aging``, ``nsga2``: the generations before the run has ``population`` trained members). Under the search's
start (:mod:`search_space.starts`) and warm start, :func:`initial_generation` proposes such a generation:

1. the warm start's members (:attr:`Proposing.initial`, the team's best trained candidates, best first) the run
   does not hold yet, as children (action ``warm start from candidate 12``): the planner finds each one's earlier
   result in the cache when the dataset and recipe match, else trains it again under this search's recipe;
2. the rest: ``start: sampled``, networks near the threshold (:func:`search_space.starts.near_threshold`, action
   ``sampled start``); ``minimal``, uniform samples of the space, as before there were starts
   (:func:`~search_space.strategies.random_sampling.sample_generation`, exactly its draws when there is no warm
   start).

:func:`start_admission` is a strategy's admission under the search's start: ``sampled`` judges the sampled
parent of each evolution run (drawn as the run will draw it) instead of the minimal genome, and that a
population strategy's first generation finds enough networks near each threshold.
"""

from __future__ import annotations

import dataclasses

from search_space.cost import genome_flops
from search_space.genome import genome_hash
from search_space.mutation import Child, ChildGenerationError, Offspring
from search_space.registry import Problem
from search_space.starts import SAMPLED, SAMPLED_START_DRAWS, near_threshold, sampled_parent, start_rng
from search_space.strategies.base import Admitting, Proposing, Strategy
from search_space.strategies.random_sampling import random_children, sample_generation

SAMPLED_START_ACTION = "sampled start"
"""The ``action`` of a child drawn near the threshold (:func:`search_space.starts.near_threshold`)."""


def warm_action(candidate_id: int) -> str:
    """The ``action`` of a child that is a warm start's member: ``warm start from candidate 12``."""
    return f"warm start from candidate {candidate_id}"


def initial_generation(proposing: Proposing) -> Offspring:
    """A generation of a population strategy's initial population: the warm start's members the run does not
    hold yet (up to ``children``, best first), then networks of the search's start (see the module docstring).

    Draws that break a constraint are counted (``attempts``), not recorded, as random samples' are;
    ``ChildGenerationError`` when too few networks are found.
    """
    p = proposing
    if not p.initial and p.start != SAMPLED:
        return sample_generation(p)
    seen = set(p.history.seen())
    children: list[Child] = []
    for member in p.initial:
        key = member.genome.canonical()
        if len(children) >= p.children or key in seen or genome_hash(key) in seen:
            continue
        flops = genome_flops(member.genome)
        if p.limits.violation(member.genome, flops) is None:  # the planner chose them under these limits
            children.append(Child(member.genome, flops, warm_action(member.id)))
            seen.add(key)
    missing = p.children - len(children)
    if missing == 0:
        return Offspring(tuple(children), (), 0)
    if p.start == SAMPLED:
        found = near_threshold(p.space, p.limits, missing, p.rng, seen)
        children += [Child(genome, flops, SAMPLED_START_ACTION) for genome, flops in found.networks]
        if len(found.networks) < missing:
            raise ChildGenerationError(f"sampled start: {found.shortfall(missing, p.limits)}", tuple(children), (),
                                       found.draws)
        return Offspring(tuple(children), (), found.draws)
    try:
        samples = random_children(p.space, missing, p.limits, p.rng, seen=frozenset(seen))
    except ChildGenerationError as exc:
        raise ChildGenerationError(str(exc), (*children, *exc.children), (), exc.attempts) from None
    return Offspring((*children, *samples.children), (), samples.attempts)


def start_admission(strategy: Strategy, admitting: Admitting, start: str, seed: int) -> list[Problem]:
    """:meth:`Strategy.admission` under the search's ``start`` and ``seed`` (the request's).

    ``minimal``: the strategy's own admission of the minimal genome. ``sampled``: an evolution run's admission
    is of its sampled parent (:func:`search_space.starts.sampled_parent`, the one the run grows from), a problem
    of ``start`` when no network was found or it has too few mutations; a population strategy's is its own
    and, for each run, that :func:`~search_space.starts.near_threshold` finds a first generation's children.
    """
    if start != SAMPLED or not strategy.has_start:
        return strategy.admission(admitting)
    a = admitting
    problems: list[Problem] = []
    if strategy.one_parent:
        for multiplier, limits in a.runs:
            parent = sampled_parent(a.space, limits, seed, multiplier)
            if parent is None:
                problems.append((("start",), f"sampled: multiplier {multiplier}: no network {limits.wanted()} in "
                                 f"{SAMPLED_START_DRAWS:,} random draws of the space; use start minimal"))
                continue
            for loc, message in strategy.admission(dataclasses.replace(a, start=parent, runs=[(multiplier, limits)])):
                at_start = loc == ("children",) or loc[:1] == ("flops_multipliers",)
                problem = (("start",), f"sampled: the parent drawn near the threshold: {message}") if at_start else (
                    loc, message)
                if problem not in problems:
                    problems.append(problem)
        return problems
    problems = strategy.admission(a)
    for multiplier, limits in [] if problems else a.runs:
        found = near_threshold(a.space, limits, a.children, start_rng(seed, multiplier))
        if len(found.networks) < a.children:
            problems.append((("start",), f"sampled: multiplier {multiplier}: {found.shortfall(a.children, limits)} "
                             f"for a first generation of {a.children} children; use start minimal"))
    return problems
