"""A validated search request as what the planner records (:class:`core.planner.NewSearch`).

The API hands it to :meth:`core.orchestrator.Orchestrator.create_search`, the one door
through which a search is written; tests and benchmarks hand it to
:func:`core.orchestrator.create_search`.
"""

from __future__ import annotations

from core.datasets.catalog import DatasetSpec
from core.planner import NewSearch
from search_space.devices import DeviceProfile
from search_space.space import SearchSpace
from server.schemas.searches import SearchRequest


def new_search(
    team_id: int, request: SearchRequest, dataset: DatasetSpec, device: DeviceProfile, space: SearchSpace,
    device_id: int | None = None, dataset_snapshot: str | None = None,
) -> NewSearch:
    """The search ``request`` of team ``team_id`` asks for, on ``dataset``, ``device`` and ``space``.

    ``device_id``: the row of the team's own profile ``device`` is (``None``: a built-in).
    ``dataset_snapshot``: the dataset's fingerprint (:mod:`core.datasets.snapshot`; ``None``: not checked).
    """
    return NewSearch(
        team_id=team_id, dataset=dataset, device=device, space=space, base_flops=request.base_flops_on(device),
        flops_multipliers=tuple(request.flops_multipliers), generations=request.generations,
        children=request.children, recipe=request.recipe(),
        request=request.model_dump(mode="json", exclude_unset=True), device_id=device_id,
        measure_on_board=request.measure_on_board, objective=request.objective, strategy=request.run_strategy(),
        mutation_reach=request.mutation,
        fidelity=request.fidelity, inherit=request.inherit, strategy_params=request.strategy_params(),
        precision=request.precision, constraints=tuple(request.constraints), dataset_snapshot=dataset_snapshot,
        predictor=request.predictor, start=request.start, warm_start=request.warm_start, prune=request.prune,
    )
