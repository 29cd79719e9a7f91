"""The mutation operator R_m (the paper, §III.B, eq. 1–2) and child generation.

:func:`mutate` is a pure function of (parent, space, rng): it performs exactly one
action, chosen uniformly among the actions that are possible from the parent:

- ``input_size``: the input side moves by one step (±2 by default);
- ``add_block`` / ``remove_block``: a stride-1 copy of a block is inserted after it,
  or a block is removed (never leaving fewer than two stride-2 blocks);
- ``block.<param>``: one parameter of one block changes (kernel size ±1, filters ±4,
  expand filters ±8, the other activation, the other stride);
- ``head_filters``: the head width moves by one step (±2).

The child is always a valid genome inside the space and differs from the parent.
:func:`spawn_children` draws N_c children within a run's :class:`~search_space.constraints.Limits`
(its Flops threshold and, under the ``sram`` and ``flash`` constraints, the device's memories)
and keeps every genome it rejected, with its Flops, the constraint it broke and the reason.

The *reach* of a move (``mutation``, one of :data:`search_space.reaches.REACHES`) says how far a numeric
value may go:

- ``"step"`` (the default, the paper's operator as above): ±1 natural step;
- ``"resample"``: the changed value is drawn uniformly from every *other* value its range
  admits: ``input_size`` from :meth:`SearchSpace.input_sizes`, ``head_filters`` and a
  block's ``kernel_size``, ``filters`` and ``expand_filters`` from every integer of their
  :class:`IntRange` (a range's ``step`` is how ``"step"`` moves through it, not a grid:
  the space admits every integer inside, as ``in`` and ``random_genome`` do). Activation,
  stride, ``add_block`` and ``remove_block`` are the same under both.

From the minimal parent ±1 steps grow a network by ~0.04 MFlops per generation; resample
reaches the whole range in one move, as the paper's "randomly performs one of a set of
possible actions" also reads. The draw is the same under both reaches (a kind, then one
of its actions, then one of that action's outcomes, each uniformly): only the outcome
lists differ, so ``"step"`` gives exactly the genomes it gave before ``mutation`` existed.

:func:`collect_children` is the rejection loop shared by every strategy: it takes a
"propose one genome" callable and handles the constraints, the rejected records, the
deduplication and the bounded attempts (:mod:`search_space.strategies` uses it too).
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Any

from search_space.constraints import LATENCY, Limits
from search_space.cost import genome_flops
from search_space.genome import MIN_STRIDE2_BLOCKS, Block, Genome, Stride, genome_hash
from search_space.reaches import REACHES, STEP
from search_space.space import SearchSpace, space_violations

MutationReach = str
"""The name of a mutation reach registered in :data:`search_space.reaches.REACHES`."""


def _check_reach(mutation: str) -> None:
    REACHES.get(mutation)  # ValueError naming the registered reaches


@dataclass(frozen=True, slots=True)
class Mutation:
    child: Genome
    action: str
    """What changed, e.g. ``blocks[2].kernel_size 5->6`` or ``add_block at 3``."""


Outcome = Callable[[], Mutation]
"""One way an action can turn out (the child it makes, built when drawn)."""


def _with_block(parent: Genome, index: int, block: Block) -> Genome:
    blocks = list(parent.blocks)
    blocks[index] = block
    return parent.replace(blocks=tuple(blocks))


def _actions(
    parent: Genome, space: SearchSpace, mutation: MutationReach = STEP
) -> list[tuple[str, list[Outcome]]]:
    """Every action possible from ``parent``: its kind and every outcome it can have, in draw order.

    ``mutation`` sets the numeric outcomes: ±1 step (``"step"``) or every other value of the range (``"resample"``).
    """
    reach = REACHES.get(mutation)
    steps = reach.values
    actions: list[tuple[str, list[Outcome]]] = []

    def input_size(new: int) -> Outcome:
        return lambda: Mutation(parent.replace(input_size=new), f"input_size {parent.input_size}->{new}")

    def head_filters(new: int) -> Outcome:
        return lambda: Mutation(parent.replace(head_filters=new), f"head_filters {parent.head_filters}->{new}")

    sizes = reach.input_sizes(parent.input_size, space)
    if sizes:
        actions.append(("input_size", [input_size(new) for new in sizes]))
    heads = steps(parent.head_filters, space.head_filters)
    if heads:
        actions.append(("head_filters", [head_filters(new) for new in heads]))

    n = len(parent.blocks)
    stride2 = sum(1 for b in parent.blocks if b.stride == 2)
    if n < space.num_blocks.high:
        actions.append(("add_block", [_add_block(parent, space, at) for at in range(n)]))
    removable = [i for i, b in enumerate(parent.blocks) if b.stride == 1 or stride2 > MIN_STRIDE2_BLOCKS]
    if n > max(space.num_blocks.low, MIN_STRIDE2_BLOCKS) and removable:
        actions.append(("remove_block", [_remove_block(parent, at) for at in removable]))

    for i, block in enumerate(parent.blocks):
        for name in ("kernel_size", "filters", "expand_filters"):
            moves = steps(getattr(block, name), getattr(space, name))
            if moves:
                actions.append((f"block.{name}", _block_changes(parent, i, name, moves)))
        other_acts = [a for a in space.activations if a != block.activation]
        if other_acts:
            actions.append(("block.activation", _block_changes(parent, i, "activation", other_acts)))
        other_strides = [s for s in space.strides if s != block.stride]
        if block.stride == 2 and stride2 <= MIN_STRIDE2_BLOCKS:
            other_strides = []
        if other_strides:
            actions.append(("block.stride", _block_changes(parent, i, "stride", other_strides)))
    return actions


def _add_block(parent: Genome, space: SearchSpace, at: int) -> Outcome:
    """A stride-1 copy of block ``at`` inserted after it."""
    def build() -> Mutation:
        source = parent.blocks[at]
        stride: Stride = 1 if 1 in space.strides else 2
        new_block = dataclasses.replace(source, stride=stride, expand_filters=source.expand_filters)
        blocks = (*parent.blocks[: at + 1], new_block, *parent.blocks[at + 1 :])
        return Mutation(parent.replace(blocks=blocks), f"add_block at {at + 1}")
    return build


def _remove_block(parent: Genome, at: int) -> Outcome:
    def build() -> Mutation:
        return Mutation(parent.replace(blocks=parent.blocks[:at] + parent.blocks[at + 1 :]), f"remove_block at {at}")
    return build


def _block_changes(parent: Genome, index: int, name: str, choices: Sequence[int | str]) -> list[Outcome]:
    def change(new: int | str) -> Outcome:
        def build() -> Mutation:
            old = getattr(parent.blocks[index], name)
            changes: dict[str, Any] = {name: new}
            child = _with_block(parent, index, dataclasses.replace(parent.blocks[index], **changes))
            return Mutation(child, f"blocks[{index}].{name} {old}->{new}")
        return build
    return [change(new) for new in choices]


ACTION_KINDS: tuple[str, ...] = (
    "input_size",
    "head_filters",
    "add_block",
    "remove_block",
    "block.kernel_size",
    "block.filters",
    "block.expand_filters",
    "block.activation",
    "block.stride",
)


def mutate(parent: Genome, space: SearchSpace, rng: random.Random, mutation: MutationReach = STEP) -> Mutation:
    """R_m: one random action applied to ``parent``; the child lies in ``space``.

    The parent itself must lie in ``space`` (``ValueError`` naming the field otherwise).
    Actions are grouped by kind and a kind is drawn uniformly, so that a deep network
    does not make block edits crowd out input-size and head changes. ``mutation`` is the
    reach of a numeric change (see the module docstring); ``"step"`` is the paper's.
    """
    return _Mutator(parent, space, mutation).draw(rng)


class _Mutator:
    """The actions possible from one parent, worked out once and drawn from many times."""

    def __init__(self, parent: Genome, space: SearchSpace, mutation: MutationReach = STEP) -> None:
        _check_reach(mutation)
        problems = space_violations(parent, space)
        if problems:
            raise ValueError(f"parent is outside the search space: {problems[0]}")
        by_kind: dict[str, list[list[Outcome]]] = {}
        for kind, outcomes in _actions(parent, space, mutation):
            by_kind.setdefault(kind, []).append(outcomes)
        if not by_kind:
            raise ValueError("parent: no mutation is possible inside this search space")
        self.kinds = sorted(by_kind, key=ACTION_KINDS.index)
        self.by_kind = by_kind

    def draw(self, rng: random.Random) -> Mutation:
        kind = rng.choice(self.kinds)
        return rng.choice(rng.choice(self.by_kind[kind]))()


def mutation_children(parent: Genome, space: SearchSpace, mutation: MutationReach = STEP) -> frozenset[Genome]:
    """Every distinct genome one mutation of ``parent`` with ``mutation``'s reach can make (the parent excluded)."""
    children = {outcome().child for _, outcomes in _actions(parent, space, mutation) for outcome in outcomes}
    children.discard(parent)
    return frozenset(children)


def distinct_children(
    parent: Genome, space: SearchSpace, limits: Limits | None = None, mutation: MutationReach = STEP
) -> int:
    """How many distinct genomes one mutation of ``parent`` can make (within every constraint of ``limits``).

    :func:`spawn_children` can find at most this many children of ``parent`` for a generation
    (with the same ``mutation`` reach and limits).
    """
    children = mutation_children(parent, space, mutation)
    if limits is None:
        return len(children)
    return sum(1 for child in children if limits.violation(child) is None)


@dataclass(frozen=True, slots=True)
class Child:
    genome: Genome
    flops: int
    action: str
    parent_id: int | None = None
    """The candidate id of the parent it was mutated from, when the strategy has one per child (aging)."""


@dataclass(frozen=True, slots=True)
class Rejected:
    genome: Genome
    flops: int
    action: str
    reason: str
    """What it is recorded with: the constraint and both figures (:attr:`search_space.constraints.Violation.reason`,
    ``flops_over_threshold: 14000000 > 13400000 flops``, ``sram: 1,108,480 > 327,680 bytes (fp32 arena)``)."""
    constraint: str
    """The constraint it broke (a name of :data:`search_space.constraints.CONSTRAINTS`)."""
    parent_id: int | None = None
    """As :attr:`Child.parent_id`."""


@dataclass(frozen=True, slots=True)
class Offspring:
    children: tuple[Child, ...]
    rejected: tuple[Rejected, ...]
    attempts: int


class ChildGenerationError(RuntimeError):
    """Too many attempts without finding N_c distinct children within the run's limits.

    ``children`` and ``rejected`` hold what was found before giving up, so that a caller
    can still record the rejected genomes.
    """

    def __init__(
        self,
        message: str,
        children: tuple[Child, ...] = (),
        rejected: tuple[Rejected, ...] = (),
        attempts: int = 0,
    ) -> None:
        super().__init__(message)
        self.children = children
        self.rejected = rejected
        self.attempts = attempts


@dataclass(frozen=True, slots=True)
class Proposal:
    """One genome a strategy proposes as a child: what it is, how it came about and from which parent."""

    genome: Genome
    action: str
    parent_id: int | None = None


def collect_children(
    propose: Callable[[], Proposal],
    n_children: int,
    limits: Limits,
    max_attempts: int,
    tries: str,
    seen: AbstractSet[str] = frozenset(),
) -> Offspring:
    """Call ``propose`` until it has given ``n_children`` distinct genomes within every constraint of ``limits``.

    Every call is one attempt. A genome that breaks a constraint (the first, in order:
    :meth:`Limits.violation`) is recorded in ``rejected`` the first time, with the constraint
    and the reason, and redrawn; a genome already proposed in this call (accepted or rejected)
    or in ``seen`` (its :meth:`Genome.canonical` string or its :meth:`Genome.hash`: either
    matches) is redrawn without being recorded. After
    ``max_attempts`` attempts without enough children, :class:`ChildGenerationError`
    carries what was found; ``tries`` names the attempts in its message (``mutations of
    <parent>``).
    """
    if n_children < 1:
        raise ValueError(f"n_children: must be at least 1 (got {n_children})")
    children: list[Child] = []
    rejected: list[Rejected] = []
    drawn: set[str] = set()
    attempts = 0
    while len(children) < n_children:
        if attempts >= max_attempts:
            raise ChildGenerationError(
                f"found {len(children)} of {n_children} children {limits.wanted()} after "
                f"{attempts} {tries} ({_rejected_text(rejected, limits)})",
                children=tuple(children),
                rejected=tuple(rejected),
                attempts=attempts,
            )
        attempts += 1
        proposal = propose()
        key = proposal.genome.canonical()
        if key in drawn:
            continue
        drawn.add(key)
        if seen and (key in seen or genome_hash(key) in seen):
            continue
        flops = genome_flops(proposal.genome)
        broken = limits.violation(proposal.genome, flops)
        if broken is not None:
            rejected.append(Rejected(proposal.genome, flops, proposal.action, broken.reason, broken.constraint,
                                     proposal.parent_id))
            continue
        children.append(Child(proposal.genome, flops, proposal.action, proposal.parent_id))
    return Offspring(children=tuple(children), rejected=tuple(rejected), attempts=attempts)


def _rejected_text(rejected: Sequence[Rejected], limits: Limits) -> str:
    """``5 distinct genomes over the threshold`` (latency alone), else ``5 distinct genomes rejected: 3 latency,
    2 sram``."""
    if limits.constraints == (LATENCY,) or all(r.constraint == LATENCY for r in rejected):
        return f"{len(rejected)} distinct genomes over the threshold"
    counts = [(name, sum(r.constraint == name for r in rejected)) for name in limits.constraints]
    return f"{len(rejected)} distinct genomes rejected: " + ", ".join(f"{n} {name}" for name, n in counts if n)


def spawn_children(
    parent: Genome,
    space: SearchSpace,
    n_children: int,
    limits: Limits,
    rng: random.Random,
    max_attempts: int | None = None,
    mutation: MutationReach = STEP,
) -> Offspring:
    """Eq. 2 with the run's constraints: N_c distinct children of ``parent`` within ``limits``.

    Children that break a constraint are recorded in ``rejected`` (each distinct genome once) and
    resampled. A child equal to one already accepted or rejected in this generation is
    redrawn without being recorded again. After
    ``max_attempts`` draws (default ``50 * n_children``) without enough children,
    :class:`ChildGenerationError` says how many were found. ``mutation`` is the reach of
    each move (:func:`mutate`).
    """
    if n_children < 1:
        raise ValueError(f"n_children: must be at least 1 (got {n_children})")
    limit = max_attempts if max_attempts is not None else 50 * n_children
    mutator = _Mutator(parent, space, mutation)

    def propose() -> Proposal:
        m = mutator.draw(rng)
        return Proposal(m.child, m.action)

    return collect_children(propose, n_children, limits, limit, f"mutations of {parent.canonical()}")
