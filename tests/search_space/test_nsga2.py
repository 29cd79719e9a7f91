"""NSGA-II, the pareto objective's strategy (search_space.strategies.nsga2): its population and its children."""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass, replace

import pytest

from search_space.constraints import LATENCY, REJECTED_OVER_THRESHOLD
from search_space.cost import genome_flops
from search_space.devices import STM32F746G_DISCO
from search_space.genome import Genome
from search_space.mutation import ChildGenerationError, Mutation
from search_space.pareto import Objectives, genome_objectives, standings, survivor_selection
from search_space.registry import resolve_parameters
from search_space.space import DEFAULT_SPACE, in_search_space, random_genome
from search_space.strategies import (
    NSGA2,
    NSGA2_ATTEMPTS_PER_CHILD,
    RANDOM_SAMPLE_ACTION,
    Member,
    Proposing,
    nsga2_children,
    nsga2_population,
)
from testkit.limits import flops_only
from tests.search_space.test_mutation import diff_kind


def members(n: int, seed: int = 0, per_generation: int = 4) -> list[Member]:
    """``n`` members with distinct random genomes, a random penalty and their objectives on the STM32F746G."""
    rng = random.Random(seed)
    genomes: dict[Genome, None] = {}
    while len(genomes) < n:
        genomes[random_genome(rng)] = None
    result = []
    for i, genome in enumerate(genomes):
        penalty = rng.random()
        result.append(Member(id=100 + i, genome=genome, penalty=penalty, order=i, generation=1 + i // per_generation,
                             objectives=genome_objectives(penalty, genome, STM32F746G_DISCO, "int8")))
    return result


def at(member: Member, *objectives: float) -> Member:
    error, latency, arena = objectives
    return replace(member, penalty=error, objectives=Objectives(error, latency, int(arena)))


@dataclass(frozen=True)
class History:
    held: Sequence[Member]
    seen_genomes: frozenset[str] = frozenset()

    def members(self) -> Sequence[Member]:
        return self.held

    def seen(self) -> frozenset[str]:
        return self.seen_genomes | {m.genome.canonical() for m in self.held}


def proposing(history: Sequence[Member], population: int, children: int = 4, threshold: int = 10**12,
              seed: int = 0) -> Proposing:
    params = resolve_parameters(NSGA2.parameters, {"population": population}, children)
    return Proposing(space=DEFAULT_SPACE, children=children, limits=flops_only(threshold), rng=random.Random(seed),
                     mutation="step", params=params, parent=history[0].genome if history else random_genome(
                         random.Random(0)), history=History(history))


# -- the population ---------------------------------------------------------------------------------------------


def test_the_population_is_replayed_generation_by_generation() -> None:
    m = members(6)
    gen1 = [replace(at(m[0], 0.1, 3.0, 300), generation=1), replace(at(m[1], 0.5, 0.5, 50), generation=1),
            replace(at(m[2], 0.3, 1.0, 100), generation=1), replace(at(m[3], 0.6, 3.5, 400), generation=1)]
    # generation 2: m4 dominates m2; m5 is the most accurate. Of the front m0, m1, m4, m5 the most crowded, m4, goes.
    gen2 = [replace(at(m[4], 0.2, 0.6, 60), generation=2), replace(at(m[5], 0.05, 4.0, 500), generation=2)]
    assert nsga2_population(gen1, 3) == gen1[:3], "m3 is dominated by m0"
    assert [p.id for p in nsga2_population([*gen2, *gen1], 3)] == [m[0].id, m[1].id, m[5].id]
    assert nsga2_population([*gen1, *gen2], 6) == [*gen1, *gen2], "while it fits, everyone stays"
    assert nsga2_population([], 3) == []


def test_the_population_is_elitist_selection_iterated_over_generations() -> None:
    history = members(24, seed=1)
    size = 6
    population: list[Member] = []
    for generation in sorted({m.generation for m in history}):
        pool = sorted([*population, *(m for m in history if m.generation == generation)], key=lambda m: -m.order)
        keep = survivor_selection([p.objectives.point for p in pool if p.objectives], size)
        population = sorted((pool[i] for i in keep), key=lambda m: m.order)
    assert nsga2_population(history, size) == population
    assert nsga2_population(random.Random(2).sample(history, len(history)), size) == population


def test_population_argument_errors() -> None:
    history = members(5)
    with pytest.raises(ValueError, match="size: must be at least 1"):
        nsga2_population(history, 0)
    with pytest.raises(ValueError, match="share order 2"):
        nsga2_population([*history, replace(history[0], id=1, order=2)], 3)
    with pytest.raises(ValueError, match="member 100: has no objectives"):
        nsga2_population([replace(history[0], objectives=None), *history[1:]], 2)


# -- the children -----------------------------------------------------------------------------------------------


def test_children_are_mutations_of_tournament_winners_and_the_worst_never_wins() -> None:
    population = members(8, seed=2)
    by_id = {m.id: m for m in population}
    threshold = sorted(genome_flops(m.genome) for m in population)[4]
    off = nsga2_children(population, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(0))
    assert len({c.genome for c in off.children}) == 8
    for c in off.children:
        assert c.parent_id in by_id and in_search_space(c.genome)
        assert c.flops == genome_flops(c.genome) <= threshold
        diff_kind(by_id[c.parent_id].genome, Mutation(c.genome, c.action))
    for r in off.rejected:
        assert r.parent_id in by_id and r.constraint == LATENCY and r.flops > threshold
        assert r.reason.startswith(REJECTED_OVER_THRESHOLD)
    youngest_first = sorted(population, key=lambda m: -m.order)
    standing = standings([m.objectives.point for m in youngest_first if m.objectives])
    worst = youngest_first[standing.index(len(population) - 1)]
    parents = {c.parent_id for c in off.children} | {r.parent_id for r in off.rejected}
    assert len(parents) > 2 and worst.id not in parents, "the worst loses every tournament of two"
    assert nsga2_children(population, DEFAULT_SPACE, 8, flops_only(threshold), random.Random(0)) == off


def test_children_argument_errors_and_giving_up() -> None:
    population = members(3)
    with pytest.raises(ValueError, match="population: must hold at least one member"):
        nsga2_children([], DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0))
    with pytest.raises(ValueError, match="mutation: must be one of step, resample"):
        nsga2_children(population, DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0), "wide")
    with pytest.raises(ValueError, match="has no objectives"):
        nsga2_children([replace(population[0], objectives=None)], DEFAULT_SPACE, 1, flops_only(10**9), random.Random(0))
    with pytest.raises(ChildGenerationError) as info:
        nsga2_children(population, DEFAULT_SPACE, 2, flops_only(0), random.Random(0))
    assert info.value.attempts == NSGA2_ATTEMPTS_PER_CHILD * 2 and "binary tournament winners" in str(info.value)


# -- proposing a generation -------------------------------------------------------------------------------------


def test_a_run_samples_the_space_until_its_population_is_full() -> None:
    history = members(5)
    off = NSGA2.propose(proposing(history, population=6, threshold=10**9))
    assert len(off.children) == 4 and off.rejected == ()
    assert {(c.action, c.parent_id) for c in off.children} == {(RANDOM_SAMPLE_ACTION, None)}
    assert not {c.genome for c in off.children} & {m.genome for m in history}


def test_a_full_population_proposes_nsga2_children_reproducibly() -> None:
    history = members(12, seed=3)
    p = proposing(history, population=6, children=4, seed=5)
    off = NSGA2.propose(p)
    population = {m.id for m in nsga2_population(history, 6)}
    assert len(off.children) == 4 and {c.parent_id for c in off.children} <= population
    assert not {c.genome for c in off.children} & {m.genome for m in history}, "the run's genomes are not proposed"
    assert NSGA2.propose(proposing(history, population=6, children=4, seed=5)) == off
    assert NSGA2.propose(proposing(history, population=6, children=4, seed=6)) != off


def test_nsga2_shares_agings_population_field() -> None:
    from search_space.strategies import AGING, STRATEGIES

    assert NSGA2.parameters[0] is STRATEGIES.get(AGING).parameters[0]
    assert resolve_parameters(NSGA2.parameters, {}, 3) == {"population": 12}
