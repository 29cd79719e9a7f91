"""Search strategies: which genomes a run trains next (pure: no I/O, no torch), one module per strategy.

A strategy turns a run's trained candidates into the next generation's children within
the run's :class:`~search_space.constraints.Limits` (its Flops threshold and, under the
``sram`` and ``flash`` constraints, the device's memories at the search's precision). Every
one of them returns an :class:`~search_space.mutation.Offspring` and shares the rejection loop
of :func:`~search_space.mutation.collect_children`: a genome that breaks a constraint is
recorded once in ``rejected`` (with the constraint and the reason, ``flops_over_threshold:
...`` or ``sram: ...``) and redrawn, a genome already drawn in the generation or listed in ``seen`` is redrawn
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

- ``nsga2``: NSGA-II (Deb et al. 2002), the pareto objective's strategy: the population kept
  by non-dominated sorting and crowding over each member's error, latency and arena
  (:func:`nsga2_population`), each child a mutation of a binary tournament's winner
  (:func:`nsga2_children`). It needs :attr:`Member.objectives` and is not registered: the pareto
  objective names it (:mod:`search_space.objectives`).

Each strategy is a :class:`~search_space.strategies.base.Strategy`, all but ``nsga2`` registered in :data:`STRATEGIES`
(:mod:`search_space.registry`) by its module: its name, parameters, admission under a threshold and
proposal. The request schema, admission, the planner, the CLI, the demo and the dashboard ask the
registry; adding a strategy is one module that registers it (it gets every constraint for free
by passing :attr:`Proposing.limits` to ``collect_children``) (imported below, or by whoever uses it).

Conventions:

- ``seen`` holds genomes' canonical strings (:meth:`Genome.canonical`) or their hashes
  (:meth:`Genome.hash`, 16 hex digits), as the candidates table stores both: a proposal is
  skipped when either is in it (the two forms cannot collide), so a caller may pass whichever
  column it selected, or a mix.
- A :class:`Member`'s ``penalty`` is lower-is-better; a tournament's ties go to the
  younger member (the higher ``order``), in the spirit of aging. A NaN penalty loses to
  every number.
"""


from search_space.strategies.base import STRATEGIES, Admitting, Member, Proposing, RunHistory, Strategy

# isort: split
# Registration order is the registry's order (the first is the default): keep evolution first.
from search_space.strategies.evolution import EVOLUTION

# isort: split
from search_space.strategies.random_sampling import (
    RANDOM,
    RANDOM_ATTEMPTS_PER_CHILD,
    RANDOM_ATTEMPTS_PER_GENERATION,
    RANDOM_SAMPLE_ACTION,
    random_children,
)

# isort: split
from search_space.strategies.aging import (
    AGING,
    AGING_ATTEMPTS_PER_CHILD,
    aging_children,
    aging_population,
    tournament,
)

# isort: split
from search_space.strategies.nsga2 import NSGA2, NSGA2_ATTEMPTS_PER_CHILD, nsga2_children, nsga2_population

StrategyName = str
"""The name of a strategy registered in :data:`STRATEGIES`."""

__all__ = [
    "AGING",
    "AGING_ATTEMPTS_PER_CHILD",
    "EVOLUTION",
    "NSGA2",
    "NSGA2_ATTEMPTS_PER_CHILD",
    "RANDOM",
    "RANDOM_ATTEMPTS_PER_CHILD",
    "RANDOM_ATTEMPTS_PER_GENERATION",
    "RANDOM_SAMPLE_ACTION",
    "STRATEGIES",
    "Admitting",
    "Member",
    "Proposing",
    "RunHistory",
    "Strategy",
    "StrategyName",
    "aging_children",
    "aging_population",
    "nsga2_children",
    "nsga2_population",
    "random_children",
    "tournament",
]
