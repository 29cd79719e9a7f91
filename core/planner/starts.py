"""Where each run of a search starts: its search's ``start`` and ``warm_start``, as generation 1 is spawned.

:func:`run_start` is what :func:`core.planner.searches.start_search` grows generation 1 of a run
from:

- ``warm_start``: the team's best trained candidates of earlier searches on the same dataset
  (:func:`warm_candidates`) that meet the run's constraints and lie in the search's space, recorded
  best first in :attr:`Run.started_from <core.db.models.Run.started_from>` (``[]`` when none
  qualified: the run then starts as ``start`` says). An evolution run takes the best one as its
  first parent, named as generation 1's parent (its children are its mutations; under ``inherit``
  they start from its weights where its search kept its checkpoint, else from scratch; it is not
  trained again). A population strategy's initial generations take them as children
  (:attr:`search_space.strategies.Proposing.initial`, :func:`started_members`;
  :func:`search_space.strategies.starting.initial_generation`).
- otherwise ``start``: ``minimal``, the space's minimal genome; ``sampled``, an evolution run's
  parent drawn near the threshold (:func:`search_space.starts.sampled_parent`, the one admission
  judged). A population strategy's start is its initial generations', drawn as they are proposed.

Never another team's candidates: the search's ``team_id`` is in the query. A candidate's penalty
is compared as its search recorded it (a different recipe's or penalty's figures rank alike).
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.db.models import Candidate, DeviceProfileRow, Run, Search
from core.planner.objectives import search_strategy
from core.simulated import reusable_by
from core.states import RANKED
from search_space.constraints import Limits
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.mutation import distinct_children
from search_space.registry import resolve_parameters
from search_space.space import SearchSpace, in_search_space, minimal_parent
from search_space.starts import SAMPLED, SAMPLED_START_DRAWS, sampled_parent
from search_space.strategies import Member

WARM_START_SCANNED = 2_000
"""At most this many of the team's trained candidates under a run's threshold, the lowest penalties first, are
judged for its warm start (each needs its memory predicted): the best of a long history are among the first."""


@dataclass(frozen=True, slots=True)
class RunStart:
    """What generation 1 of a run grows from: the first parent and its candidate id (``None``: not a candidate)."""

    parent: Genome
    parent_id: int | None = None


def run_start(session: Session, search: Search, run: Run, space: SearchSpace) -> RunStart | str:
    """Where ``run`` starts (see the module docstring), recording its warm start; a string: why it cannot."""
    strategy = search_strategy(search)
    device = session.get_one(DeviceProfileRow, search.device_id).profile()
    limits = Limits.on(device, run.flops_threshold, search.precision, search.constraints)
    if search.warm_start and strategy.has_start:
        params = resolve_parameters(strategy.parameters, search.strategy_params or {}, search.children)
        mutations = (search.children, search.mutation_reach) if strategy.one_parent else None
        warm = warm_candidates(session, search, space, limits, strategy.start_size(params), mutations)
        run.started_from = [c.id for c in warm]
        if warm and strategy.one_parent:
            return RunStart(Genome.from_dict(warm[0].genome), warm[0].id)
    if search.start == SAMPLED and strategy.one_parent and sampled_parent(space, limits, search.seed,
                                                                          run.multiplier) is None:
        return f"sampled start: no network {limits.wanted()} in {SAMPLED_START_DRAWS:,} random draws of the space"
    return RunStart(start_genome(search, run, device))


def start_genome(search: Search, run: Run, device: DeviceProfile) -> Genome:
    """The genome ``run``'s children without a parent candidate are mutations of (what a candidate's page shows as
    their parent): a sampled evolution run's sampled parent, else the space's minimal genome."""
    space = SearchSpace.from_overrides(search.search_space)
    if search.start == SAMPLED and search_strategy(search).one_parent:
        limits = Limits.on(device, run.flops_threshold, search.precision, search.constraints)
        parent = sampled_parent(space, limits, search.seed, run.multiplier)
        if parent is not None:
            return parent
    return minimal_parent(space)


def warm_candidates(session: Session, search: Search, space: SearchSpace, limits: Limits, count: int,
                    mutations: tuple[int, str] | None = None) -> list[Candidate]:
    """Up to ``count`` of the team's best trained candidates for a run of ``search`` under ``limits``, best first.

    Candidates of the same team's earlier searches (a lower id) on the same dataset, ``succeeded`` or ``cached``,
    fully trained, with a penalty (best: the lowest; ties: the lower id), whose genome lies in ``space`` and meets
    every constraint of ``limits``; distinct genomes (each one's best). ``mutations`` (children, reach): each
    must also have that many distinct mutations within ``limits`` (an evolution run's parent).
    """
    rows = session.scalars(
        select(Candidate).join(Search, Search.id == Candidate.search_id)
        .where(Search.team_id == search.team_id, Search.dataset_id == search.dataset_id, Search.id < search.id,
               Candidate.status.in_(RANKED), Candidate.fully_trained.is_(True), Candidate.penalty.is_not(None),
               Candidate.flops <= limits.flops_threshold, *reusable_by(search))
        .order_by(Candidate.penalty, Candidate.id).limit(WARM_START_SCANNED)
    )
    chosen: list[Candidate] = []
    genomes: set[str] = set()
    for row in rows:
        if row.canonical in genomes:
            continue
        genomes.add(row.canonical)
        genome = Genome.from_dict(row.genome)
        if not in_search_space(genome, space) or limits.violation(genome, row.flops) is not None:
            continue
        if mutations is not None and distinct_children(genome, space, limits, mutations[1]) < mutations[0]:
            continue
        chosen.append(row)
        if len(chosen) >= count:
            break
    return chosen


def started_members(session: Session, run: Run) -> list[Member]:
    """The candidates ``run`` started from (:attr:`Run.started_from`), best first, as a strategy sees them (their
    ``order``: their rank)."""
    if not run.started_from:
        return []
    rows = {c.id: c for c in session.scalars(select(Candidate).where(Candidate.id.in_(run.started_from)))}
    return [Member(id=c.id, genome=Genome.from_dict(c.genome), penalty=float(c.penalty or 0.0), order=i)
            for i, c in enumerate(rows[i] for i in run.started_from if i in rows)]
