"""A search's own transitions: created (with its runs), started, cancelled."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, TypeVar

from sqlalchemy import exists, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from core.datasets.catalog import DatasetSpec
from core.db.models import Candidate, Dataset, DeviceProfileRow, FinalModel, Generation, Run, Search
from core.db.types import utcnow
from core.jobs import Job
from core.planner.generations import advance
from core.planner.runs import fail_run
from core.planner.starts import run_start
from core.recipe import Recipe
from core.states import ACTIVE, CandidateStatus, FinalStatus, RunStatus, SearchStatus
from core.transitions import transition
from search_space.concepts import strategy_of
from search_space.constraints import CONSTRAINTS, DEFAULT_CONSTRAINTS, constraints_problem, in_order
from search_space.devices import DeviceProfile
from search_space.fidelity import FIDELITIES, FULL
from search_space.objectives import OBJECTIVES
from search_space.precisions import PRECISIONS
from search_space.reaches import REACHES, STEP
from search_space.space import SearchSpace
from search_space.starts import STARTS
from search_space.strategies import EVOLUTION

CANCELLED_BEFORE_TRAINING = "cancelled before training"
"""The error of a child that was still queued when its search was cancelled."""

_Named = TypeVar("_Named", Dataset, DeviceProfileRow)


@dataclass(frozen=True, slots=True)
class NewSearch:
    """A validated search request, resolved against the catalog: what :func:`create_search` records."""

    team_id: int
    dataset: DatasetSpec
    device: DeviceProfile
    space: SearchSpace
    base_flops: int
    flops_multipliers: tuple[float, ...]
    generations: int
    children: int
    recipe: Recipe
    request: dict[str, Any]
    """The request body as submitted (the fields the client set), kept for the record."""
    device_id: int | None = None
    """The row of the team's own profile ``device`` is; ``None``: ``device`` is a built-in, snapshotted by name."""
    dataset_snapshot: str | None = None
    """The dataset's fingerprint as the API saw it (:mod:`core.datasets.snapshot`); ``None``: not checked."""
    measure_on_board: bool = False
    """Whether each final model's ``.tflite`` files are measured by a board agent."""
    objective: str = OBJECTIVES.default
    """What the search optimises: a name of :data:`search_space.objectives.OBJECTIVES`; it lays out the runs."""
    strategy: str = EVOLUTION
    """How runs propose children: a name of :data:`search_space.strategies.STRATEGIES`, or the objective's own
    (:meth:`~search_space.objectives.Objective.strategy_for` must accept it)."""
    mutation_reach: str = STEP
    """How far a mutation moves: a name of :data:`search_space.reaches.REACHES`."""
    fidelity: str = FULL
    """How long children train: a name of :data:`search_space.fidelity.FIDELITIES`."""
    inherit: bool = False
    strategy_params: dict[str, Any] | None = None
    """The strategy's, fidelity's and objective's parameters (aging: ``population`` and ``sample_size``; pareto:
    ``final_front``)."""
    precision: str = PRECISIONS.default
    """The format the team ships, which children's predicted memory is of: a name of
    :data:`search_space.precisions.PRECISIONS`."""
    constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS
    """What a child must meet to be trained: names of :data:`search_space.constraints.CONSTRAINTS`, ``latency``
    among them (recorded in registration order)."""
    predictor: bool = False
    """Whether a performance predictor chooses which proposed children train."""
    start: str = STARTS.default
    """Where each run starts: a name of :data:`search_space.starts.STARTS`."""
    warm_start: bool = False
    """Whether each run starts from the team's best trained candidates on the dataset."""
    prune: bool = False
    """Whether children whose learning curve cannot reach their generation's best stop early."""


def create_search(session: Session, new: NewSearch) -> int:
    """Insert the search (``queued``) and its runs as its objective lays them out (threshold: one per multiplier;
    pareto: one under the largest); the search id.

    The dataset row is a snapshot of the catalog entry, upserted by name; the device is the
    team's own profile row, or the snapshot of a built-in (see :func:`_device_id`). The objective, strategy,
    mutation reach, fidelity, precision and constraints must be registered, and the strategy go with the
    objective (``ValueError`` naming the registered ones): the database checks only the form of the first five.
    """
    objective = OBJECTIVES.get(new.objective)
    strategy_of(new.objective, new.strategy), REACHES.get(new.mutation_reach), FIDELITIES.get(new.fidelity)
    PRECISIONS.get(new.precision), STARTS.get(new.start)
    problem = constraints_problem(new.constraints)
    if problem is not None:
        raise ValueError(f"{CONSTRAINTS.concept}s: {problem}")
    search = Search(
        team_id=new.team_id,
        dataset_id=_upsert_by_name(session, Dataset, new.dataset.name, _dataset_values(new.dataset)),
        device_id=_device_id(session, new),
        status=SearchStatus.QUEUED,
        base_flops=new.base_flops,
        flops_multipliers=list(new.flops_multipliers),
        generations=new.generations,
        children=new.children,
        epochs=new.recipe.epochs,
        seed=new.recipe.seed,
        recipe=new.recipe.model_dump(mode="json"),
        search_space=new.space.to_dict(),
        request=new.request,
        measure_on_board=new.measure_on_board,
        objective=new.objective,
        strategy=new.strategy,
        mutation_reach=new.mutation_reach,
        fidelity=new.fidelity,
        inherit=new.inherit,
        strategy_params=new.strategy_params,
        precision=new.precision,
        constraints=list(in_order(new.constraints)),
        dataset_snapshot=new.dataset_snapshot,
        predictor=new.predictor,
        start=new.start,
        warm_start=new.warm_start,
        prune=new.prune,
    )
    session.add(search)
    session.flush()
    session.add_all(
        Run(search_id=search.id, multiplier=plan.multiplier, flops_threshold=plan.flops_threshold,
            status=RunStatus.QUEUED)
        for plan in objective.runs(new.flops_multipliers, new.base_flops)
    )
    return search.id


def start_search(session: Session, search_id: int) -> list[Job]:
    """Spawn generation 1 of every active run that has none yet (idempotent), from where it starts
    (:func:`core.planner.starts.run_start`); their jobs."""
    search = session.get(Search, search_id, with_for_update=True)
    if search is None or search.status not in ACTIVE:
        return []
    space = SearchSpace.from_overrides(search.search_space)
    has_generation = exists().where(Generation.run_id == Run.id)
    runs = session.scalars(
        select(Run).where(Run.search_id == search_id, Run.status.in_(ACTIVE), ~has_generation).order_by(Run.id)
    ).all()
    jobs: list[Job] = []
    for run in runs:  # where each run starts: its search's start and warm start (core.planner.starts)
        start = run_start(session, search, run, space)
        if isinstance(start, str):
            fail_run(session, search, run, f"generation 1: {start}")
            continue
        jobs += advance(session, search, run, 1, start.parent, start.parent_id)
    return jobs


def cancel_search(session: Session, search_id: int, reason: str = "cancelled by request") -> list[str]:
    """Mark the search and its unfinished runs cancelled and withdraw queued rows; the job ids to withdraw.

    Queued children become ``failed`` with :data:`CANCELLED_BEFORE_TRAINING` and queued final
    trainings ``cancelled``. Running ones stop at their next epoch (their heartbeat sees the
    search cancelled) and are recorded by their worker.
    """
    return _end_search(session, search_id, SearchStatus.CANCELLED, reason, CANCELLED_BEFORE_TRAINING)


def fail_search(session: Session, search_id: int, reason: str) -> list[str]:
    """End a search that cannot go on: ``failed`` with ``reason``, as :func:`cancel_search` ends one cancelled.

    Its unfinished runs fail with the same reason, its queued children fail with
    ``search failed: <reason>``; running children stop at their next epoch.
    """
    return _end_search(session, search_id, SearchStatus.FAILED, reason, f"search failed: {reason}"[:2000])


def _end_search(session: Session, search_id: int, status: SearchStatus, reason: str, child_error: str) -> list[str]:
    search = session.get(Search, search_id, with_for_update=True)
    if search is None or search.status not in ACTIVE:
        return []
    now = utcnow()
    transition(session, search, status, status_reason=reason, finished_at=now)
    run_error = reason if status == SearchStatus.FAILED else None
    transition(session, Run, status, Run.search_id == search_id, sources=ACTIVE, error=run_error, finished_at=now)
    job_ids = [j for j in session.scalars(
        select(Candidate.job_id).where(Candidate.search_id == search_id, Candidate.status == CandidateStatus.QUEUED)
    ) if j]
    transition(session, Candidate, CandidateStatus.FAILED, Candidate.search_id == search_id,
               sources=[CandidateStatus.QUEUED], error=child_error, finished_at=now)
    finals = session.scalars(
        select(FinalModel).join(Run, FinalModel.run_id == Run.id)
        .where(Run.search_id == search_id, FinalModel.status == FinalStatus.QUEUED)
    ).all()
    for final in finals:
        transition(session, final, status, sources=[FinalStatus.QUEUED], error=run_error, finished_at=now)
        if final.job_id:
            job_ids.append(final.job_id)
    return job_ids


# -- catalog snapshots ------------------------------------------------------------------
def _dataset_values(spec: DatasetSpec) -> dict[str, Any]:
    return {"kind": spec.kind, "path": str(spec.path) if spec.path else None, "options": dict(spec.options)}


def _device_values(profile: DeviceProfile) -> dict[str, Any]:
    return {"seconds_per_mflop": profile.seconds_per_mflop, "intercept_s": profile.intercept_s,
            "sram_bytes": profile.sram_bytes, "flash_bytes": profile.flash_bytes}


def _device_id(session: Session, new: NewSearch) -> int:
    """The device profile row of a new search: the team's own (checked), or a built-in's snapshot.

    Profile rows are never updated, so a search's profile cannot change under it: the
    built-in's snapshot is inserted on first use and must then equal the built-in.
    """
    if new.device_id is not None:
        row = session.get(DeviceProfileRow, new.device_id)
        if row is None or row.team_id != new.team_id or row.profile() != new.device:
            raise ValueError(f"device: profile row {new.device_id} is not team {new.team_id}'s {new.device.name!r}")
        return row.id
    for _ in range(2):
        row = session.scalar(select(DeviceProfileRow).where(
            DeviceProfileRow.team_id.is_(None), DeviceProfileRow.name == new.device.name))
        if row is not None:
            if row.profile() != new.device:
                raise RuntimeError(f"built-in device profile {new.device.name!r} differs from its snapshot of row "
                                   f"{row.id}, which searches use; a changed board needs a new name")
            return row.id
        try:
            created = DeviceProfileRow(team_id=None, name=new.device.name, **_device_values(new.device))
            with session.begin_nested():
                session.add(created)
            return created.id
        except IntegrityError:
            continue  # another transaction inserted it: read it
    raise RuntimeError(f"could not snapshot built-in device profile {new.device.name!r}")


def _upsert_by_name(session: Session, model: type[_Named], name: str, values: dict[str, Any]) -> int:
    """The id of the row named ``name``, refreshed with ``values`` (inserted if new, also under a race)."""
    for _ in range(2):
        row = session.scalar(select(model).where(model.name == name))
        if row is not None:
            for column, value in values.items():
                if getattr(row, column) != value:
                    setattr(row, column, value)
            return row.id
        try:
            created = model(name=name, **values)
            with session.begin_nested():
                session.add(created)
            return created.id
        except IntegrityError:
            continue  # another transaction inserted the same name: read it
    raise RuntimeError(f"could not upsert {model.__tablename__} row {name!r}")
