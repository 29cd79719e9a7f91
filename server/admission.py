"""What a search must satisfy before it is recorded, beyond its schema.

- **Size**: runs × children × generations (the children it may train) is at most
  ``AFFNAS_MAX_SEARCH_CHILDREN``, and runs × children (one generation, spawned
  while the submitting request waits) at most ``AFFNAS_MAX_GENERATION_CHILDREN``; the runs are
  its objective's (threshold: one per multiplier; pareto: one).
- **Feasibility**: every run can spawn its first generation, as its strategy judges it
  (``evolution``: the start genome has at least ``children`` distinct mutations under the
  run's Flops threshold and within the search's memory constraints on the device; ``random``,
  ``aging`` and ``nsga2``: the smallest network of the space meets them). Otherwise the search would
  fail the moment it started; it is refused with the reason instead, naming
  ``flops_multipliers`` for a threshold and ``constraints`` for a memory. Under ``start: sampled``
  an evolution run's first parent is the network its start draws near the threshold, and a population
  strategy's first generation must find enough of them (:func:`~search_space.strategies.starting.start_admission`);
  a shortfall names ``start``. ``warm_start`` is not judged here: a run whose team has no candidate that
  qualifies starts as ``start`` says.

Each problem comes back as ``(loc, message)`` for a 422 naming the field.

A search that is recorded also records its dataset's snapshot (:func:`dataset_snapshot_of`),
which every worker checks its own copy against before it trains.
"""

from __future__ import annotations

from core.datasets.catalog import DatasetSpec
from core.datasets.snapshot import cached_snapshot
from core.settings import Settings
from search_space.concepts import ALL_STRATEGIES, OBJECTIVES
from search_space.constraints import Limits
from search_space.devices import DeviceProfile
from search_space.objectives import RunPlan
from search_space.registry import Problem
from search_space.space import minimal_parent
from search_space.strategies import Admitting
from search_space.strategies.starting import start_admission
from server.schemas.searches import SearchRequest


def run_plans(request: SearchRequest, base_flops: int) -> tuple[RunPlan, ...]:
    """The runs of ``request`` as its objective lays them out (:meth:`~search_space.objectives.Objective.runs`)."""
    return OBJECTIVES.get(request.objective).runs(request.flops_multipliers, base_flops)


def size_problems(request: SearchRequest, settings: Settings, runs: int | None = None) -> list[Problem]:
    """Whether the search is within the caps; ``runs``: how many it has (default: one per multiplier)."""
    thresholds = len(request.flops_multipliers) if runs is None else runs
    children, generations = request.children, request.generations
    problems: list[Problem] = []
    total = thresholds * children * generations
    if total > settings.max_search_children:
        problems.append((("body",), f"{thresholds} thresholds × {children} children × {generations} generations = "
                         f"{total:,} children to train, over the cap of {settings.max_search_children:,} per search "
                         "(AFFNAS_MAX_SEARCH_CHILDREN)"))
    per_generation = thresholds * children
    if per_generation > settings.max_generation_children:
        problems.append((("body",), f"{thresholds} thresholds × {children} children = {per_generation:,} children "
                         f"per generation, over the cap of {settings.max_generation_children:,} "
                         "(AFFNAS_MAX_GENERATION_CHILDREN)"))
    return problems


def feasibility_problems(request: SearchRequest, base_flops: int, device: DeviceProfile) -> list[Problem]:
    """Whether every run's first generation can be proposed on ``device``, as the request's strategy judges it
    (:meth:`search_space.strategies.Strategy.admission`: evolution needs enough distinct mutations of the start
    genome under each threshold and within the memory constraints; random and aging, whose first generation
    samples the space, the smallest network of the space within them)."""
    space = request.resolved_space()
    plans = run_plans(request, base_flops)
    runs = [(plan.multiplier, Limits.on(device, plan.flops_threshold, request.precision, request.constraints))
            for plan in plans]
    admitting = Admitting(space=space, start=minimal_parent(space), children=request.children,
                          mutation=request.mutation, runs=runs)
    strategy = ALL_STRATEGIES.get(request.run_strategy())
    problems = start_admission(strategy, admitting, request.start, request.seed)
    return [(("body", *_at_multiplier(loc, plans)), message) for loc, message in problems]


def _at_multiplier(loc: tuple[str | int, ...], plans: tuple[RunPlan, ...]) -> tuple[str | int, ...]:
    """A problem of the i-th run named at its multiplier's place in the request (``flops_multipliers``, position)."""
    if len(loc) == 2 and loc[0] == "flops_multipliers" and isinstance(loc[1], int) and loc[1] < len(plans):
        return ("flops_multipliers", plans[loc[1]].position)
    return loc


def admission_problems(request: SearchRequest, settings: Settings, base_flops: int,
                       device: DeviceProfile) -> list[Problem]:
    """Every reason ``request`` cannot be recorded on ``device`` with base threshold ``base_flops``; empty when it
    can."""
    return (size_problems(request, settings, len(run_plans(request, base_flops)))
            or feasibility_problems(request, base_flops, device))


def dataset_snapshot_of(dataset: DatasetSpec, settings: Settings) -> str | None:
    """The fingerprint of ``dataset`` as the API's machine holds it (cached per stamp under the cache directory).

    ``None`` (recorded as not checked) when the API cannot list or read the dataset's files:
    the search is not refused for it, since the workers' copies are what train.
    """
    return cached_snapshot(dataset, settings.cache_dir)
