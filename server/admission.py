"""What a search must satisfy before it is recorded, beyond its schema.

- **Size**: thresholds × children × generations (the children it may train) is at most
  ``AFFNAS_MAX_SEARCH_CHILDREN``, and thresholds × children (one generation, spawned
  while the submitting request waits) at most ``AFFNAS_MAX_GENERATION_CHILDREN``.
- **Feasibility**: every run can spawn its first generation, as its strategy judges it
  (``evolution``: the start genome has at least ``children`` distinct mutations under the
  run's Flops threshold and within the search's memory constraints on the device; ``random``
  and ``aging``: the smallest network of the space meets them). Otherwise the search would
  fail the moment it started; it is refused with the reason instead, naming
  ``flops_multipliers`` for a threshold and ``constraints`` for a memory.

Each problem comes back as ``(loc, message)`` for a 422 naming the field.

A search that is recorded also records its dataset's snapshot (:func:`dataset_snapshot_of`),
which every worker checks its own copy against before it trains.
"""

from __future__ import annotations

from core.datasets.catalog import DatasetSpec
from core.datasets.snapshot import cached_snapshot
from core.settings import Settings
from search_space.constraints import Limits
from search_space.devices import DeviceProfile, flops_threshold
from search_space.space import minimal_parent
from search_space.strategies import STRATEGIES, Admitting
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


def feasibility_problems(request: SearchRequest, base_flops: int, device: DeviceProfile) -> list[Problem]:
    """Whether every run's first generation can be proposed on ``device``, as the request's strategy judges it
    (:meth:`search_space.strategies.Strategy.admission`: evolution needs enough distinct mutations of the start
    genome under each threshold and within the memory constraints; random and aging, whose first generation
    samples the space, the smallest network of the space within them)."""
    space = request.resolved_space()
    runs = [(m, Limits.on(device, flops_threshold(m, base_flops), request.precision, request.constraints))
            for m in request.flops_multipliers]
    admitting = Admitting(space=space, start=minimal_parent(space), children=request.children,
                          mutation=request.mutation, runs=runs)
    return [(("body", *loc), message) for loc, message in STRATEGIES.get(request.strategy).admission(admitting)]


def admission_problems(request: SearchRequest, settings: Settings, base_flops: int,
                       device: DeviceProfile) -> list[Problem]:
    """Every reason ``request`` cannot be recorded on ``device`` with base threshold ``base_flops``; empty when it
    can."""
    return size_problems(request, settings) or feasibility_problems(request, base_flops, device)


def dataset_snapshot_of(dataset: DatasetSpec, settings: Settings) -> str | None:
    """The fingerprint of ``dataset`` as the API's machine holds it (cached per stamp under the cache directory).

    ``None`` (recorded as not checked) when the API cannot list or read the dataset's files:
    the search is not refused for it, since the workers' copies are what train.
    """
    return cached_snapshot(dataset, settings.cache_dir)
