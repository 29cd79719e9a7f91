"""Successive halving inside a generation: what each child trains to, and who goes on to the next rung.

Under ``fidelity: halving`` a generation's children are spawned at rung 0 with the first
rung's epochs (:func:`search_space.fidelity.rung_epochs`). When the last of them is done,
:func:`next_rung` re-queues the best ``1/eta`` that are not yet fully trained, at the next
rung, from their checkpoints (best as the search's objective ranks them: the lowest penalties
under threshold; Pareto rank on the rung's error, latency and arena, then crowding, under
pareto: multi-objective successive halving); the generation closes when no child goes on.
Under ``full`` every child trains to the recipe's epochs at once, and nothing here changes it.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from core.artifacts import sha256_hex
from core.db.models import Candidate, CandidateCheckpoint, DeviceProfileRow, Generation, Search
from core.db.types import utcnow
from core.jobs import Job, JobKind, ParentWeights, job_id_for
from core.planner.objectives import contender, objective_of
from core.recipe import Recipe
from core.states import CandidateStatus
from core.transitions import transition, updated
from search_space.fidelity import DEFAULT_ETA, FIDELITIES, fully_trained
from search_space.genome import Genome
from search_space.registry import resolve_parameters


def eta_of(search: Search) -> int:
    """The halving rate of a search (its ``eta`` parameter, resolved as :func:`rungs_of` resolves it)."""
    fidelity = FIDELITIES.get(search.fidelity)
    params = resolve_parameters(fidelity.parameters, search.strategy_params or {}, search.children)
    return int(params.get("eta", DEFAULT_ETA))


def rungs_of(search: Search) -> tuple[int, ...]:
    """The epochs of each rung of ``search``'s generations: one rung, the recipe's epochs, under full fidelity."""
    epochs = Recipe.model_validate(search.recipe).epochs
    fidelity = FIDELITIES.get(search.fidelity)
    params = resolve_parameters(fidelity.parameters, search.strategy_params or {}, search.children)
    return fidelity.rungs(epochs, search.children, params)


def _in_rungs(search: Search) -> bool:
    """Whether ``search``'s children train in rungs (:attr:`search_space.fidelity.FidelityKind.in_rungs`)."""
    return FIDELITIES.get(search.fidelity).in_rungs


def first_rung(search: Search) -> dict[str, Any]:
    """The rung columns of a freshly spawned child of ``search`` (none under full fidelity)."""
    if not _in_rungs(search):
        return {}
    rungs = rungs_of(search)
    return {"rung": 0, "epochs_target": rungs[0], "fully_trained": len(rungs) == 1}


def trained_columns(session: Session, candidate: Candidate, epochs_run: int) -> dict[str, Any]:
    """``fully_trained`` of a child that just finished its job after ``epochs_run`` epochs in all.

    Only a halving child has an ``epochs_target``; under full fidelity nothing is looked up.
    """
    if candidate.epochs_target is None:
        return {}
    search = session.get_one(Search, candidate.search_id)
    if not _in_rungs(search):
        return {}
    recipe_epochs = Recipe.model_validate(search.recipe).epochs
    return {"fully_trained": fully_trained(epochs_run, candidate.epochs_target, recipe_epochs)}


def next_rung(session: Session, search: Search, generation: Generation) -> list[Job]:
    """Re-queue the children that go on from ``generation``'s current rung; their jobs (none: close it).

    Caller holds the generation's row lock, and every slotted child of the rung is done.
    """
    rungs = rungs_of(search)
    if not _in_rungs(search) or generation.rung + 1 >= len(rungs):
        return []
    at_rung = session.scalars(select(Candidate).where(
        Candidate.generation_id == generation.id, Candidate.slot.is_not(None), Candidate.rung == generation.rung,
        Candidate.status.in_((CandidateStatus.SUCCEEDED, CandidateStatus.FAILED)),
    )).all()
    going_on = [c for c in at_rung
                if c.status == CandidateStatus.SUCCEEDED and not c.fully_trained and c.penalty is not None]
    if not going_on:
        return []
    rung = generation.rung + 1
    now = utcnow()
    jobs = []
    device = session.get_one(DeviceProfileRow, search.device_id).profile()
    field = [contender(c, device, search.precision) for c in going_on]
    for candidate_id in objective_of(search).promoted(field, len(at_rung), eta_of(search)):
        job = Job(JobKind.TRAIN, candidate_id, job_id_for(JobKind.TRAIN, candidate_id, 0, rung=rung))
        if transition(session, Candidate, CandidateStatus.QUEUED, Candidate.id == candidate_id,
                      Candidate.rung == generation.rung, sources=[CandidateStatus.SUCCEEDED], rung=rung,
                      epochs_target=rungs[rung], attempts=0, job_id=job.job_id, worker=None, started_at=None,
                      finished_at=None, heartbeat_at=now, progress_epoch=None, progress_loss=None, error=None):
            jobs.append(job)
    updated(session, update(Generation).where(Generation.id == generation.id).values(rung=rung))
    return jobs


def store_checkpoint(session: Session, candidate_id: int, epochs: int, content: bytes) -> None:
    """The child's checkpoint after ``epochs`` epochs, replacing an earlier rung's."""
    session.execute(delete(CandidateCheckpoint).where(CandidateCheckpoint.candidate_id == candidate_id))
    session.add(CandidateCheckpoint(candidate_id=candidate_id, epochs=epochs, size_bytes=len(content),
                                    sha256=sha256_hex(content), content=content))


def drop_checkpoints(session: Session, search: Search, generation: Generation) -> None:
    """A closed generation's checkpoints, unless children of later generations may inherit them."""
    if search.inherit:
        return
    ids = select(Candidate.id).where(Candidate.generation_id == generation.id).scalar_subquery()
    session.execute(delete(CandidateCheckpoint).where(CandidateCheckpoint.candidate_id.in_(ids)))


def _checkpoint(session: Session, candidate_id: int) -> bytes | None:
    return session.scalar(select(CandidateCheckpoint.content).where(CandidateCheckpoint.candidate_id == candidate_id))


def child_inputs(session: Session, search: Search, candidate: Candidate) -> dict[str, Any]:
    """The :class:`~core.jobs.TrainingTask` fields of a child beyond its genome: rung, checkpoint, parent weights.

    None under full fidelity without inheritance (the task is as it always was). A child at
    a rung above 0 resumes from its own checkpoint; a rung-0 child of an ``inherit`` search
    starts from its parent's checkpoint (a cached parent's is its source's), if the parent
    was trained.
    """
    if not _in_rungs(search) and not search.inherit:
        return {}
    inputs: dict[str, Any] = {"keep_checkpoint": True, "epochs": candidate.epochs_target,
                              "rung": candidate.rung or 0}
    if candidate.rung:
        inputs["resume"] = _checkpoint(session, candidate.id)
    elif search.inherit and candidate.parent_candidate_id is not None:
        parent = session.get_one(Candidate, candidate.parent_candidate_id)
        trained_id = parent.cached_from_id if parent.status == CandidateStatus.CACHED else parent.id
        content = _checkpoint(session, trained_id) if trained_id is not None else None
        if content is not None:
            inputs["parent"] = ParentWeights(candidate_id=parent.id, genome=Genome.from_dict(parent.genome),
                                             checkpoint=content)
    return inputs
