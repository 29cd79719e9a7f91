"""What a search must satisfy before it is recorded, beyond its schema.

- **Size**: thresholds × children × generations (the children it may train) is at most
  ``AFFNAS_MAX_SEARCH_CHILDREN``, and thresholds × children (one generation, spawned
  while the submitting request waits) at most ``AFFNAS_MAX_GENERATION_CHILDREN``.
- **Feasibility**: every run can spawn its first generation: the start genome has at least
  ``children`` distinct mutations under the run's Flops threshold. Otherwise the search
  would fail the moment it started; it is refused with the reason instead.

Each problem comes back as ``(loc, message)`` for a 422 naming the field.

A search that is recorded also records its dataset's snapshot (:func:`dataset_snapshot_of`),
which every worker checks its own copy against before it trains.
"""

from __future__ import annotations

from core.catalog import DatasetSpec
from core.dataset_snapshot import cached_snapshot
from core.settings import Settings
from search_space.cost import genome_flops
from search_space.devices import flops_threshold
from search_space.mutation import distinct_children
from search_space.space import minimal_parent
from server.schemas.searches import SearchRequest

Problem = tuple[tuple[str | int, ...], str]


def size_problems(request: SearchRequest, settings: Settings) -> list[Problem]:
    thresholds, children, generations = len(request.flops_multipliers), request.children, request.generations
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


def feasibility_problems(request: SearchRequest, base_flops: int) -> list[Problem]:
    """Whether every run's first generation can be proposed: enough distinct mutations of the start genome
    under each threshold (evolution), or at least the smallest network of the space under it (random and
    aging, whose first generation samples the space)."""
    space = request.resolved_space()
    start = minimal_parent(space)
    problems: list[Problem] = []
    if request.strategy != "evolution":
        smallest = genome_flops(start)
        for i, multiplier in enumerate(request.flops_multipliers):
            threshold = flops_threshold(multiplier, base_flops)
            if smallest > threshold:
                problems.append((("body", "flops_multipliers", i),
                                 f"multiplier {multiplier}: no network of this search space fits under its threshold "
                                 f"of {threshold:,} flops (the smallest, {start.canonical()}, has {smallest:,})"))
        return problems
    everywhere = distinct_children(start, space, mutation=request.mutation)
    if everywhere < request.children:
        problems.append((("body", "children"), f"{request.children} children per generation, but the start genome "
                         f"{start.canonical()} has only {everywhere} distinct mutations in this search space"))
        return problems
    for i, multiplier in enumerate(request.flops_multipliers):
        threshold = flops_threshold(multiplier, base_flops)
        fits = distinct_children(start, space, threshold, mutation=request.mutation)
        if fits < request.children:
            problems.append((("body", "flops_multipliers", i),
                             f"multiplier {multiplier}: only {fits} distinct mutations of the start genome "
                             f"{start.canonical()} fit under its threshold of {threshold:,} flops "
                             f"({request.children} children asked for)"))
    return problems


def admission_problems(request: SearchRequest, settings: Settings, base_flops: int) -> list[Problem]:
    """Every reason ``request`` cannot be recorded with base threshold ``base_flops``; empty when it can."""
    return size_problems(request, settings) or feasibility_problems(request, base_flops)


def dataset_snapshot_of(dataset: DatasetSpec, settings: Settings) -> str | None:
    """The fingerprint of ``dataset`` as the API's machine holds it (cached per stamp under the cache directory).

    ``None`` (recorded as not checked) when the API cannot list or read the dataset's files:
    the search is not refused for it, since the workers' copies are what train.
    """
    return cached_snapshot(dataset, settings.cache_dir)
