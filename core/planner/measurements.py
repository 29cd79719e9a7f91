"""Board in the loop: a final model's ``.tflite`` files measured on a team's board by ``affnas board-agent``.

In a search submitted with ``measure_on_board``, a final model that succeeded with its
TFLite files gets one ``board_measurements`` row per precision (fp32, int8), each with a
``measure`` job on the board queue. A board agent claims one (``queued → running``), runs
the team's command on the file and finishes it once: ``succeeded`` with the command's
reading, or ``failed`` with the reason and the command's stderr. A measurement never
changes its search, run or final model: a board that cannot measure loses nothing else.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.artifacts import ARTIFACT_FILES, TFLITE_ARTIFACTS
from core.board import CommandOutcome
from core.db.models import BoardMeasurement, Candidate, FinalArtifact, FinalModel, Run, Search
from core.db.types import utcnow
from core.jobs import Job, JobKind, MeasureTask, job_id_for
from core.states import MeasurementStatus
from core.transitions import transition


def queue_measurements(session: Session, search: Search, run: Run, final: FinalModel) -> list[Job]:
    """One queued measurement (and its job) per ``.tflite`` of ``final``, a succeeded final model of ``run``.

    Nothing unless the search asked for board measurements and the final model has its
    TFLite files (a worker without ``affnas[tflite]`` records why it has none).
    """
    if not search.measure_on_board:
        return []
    kinds = set(session.scalars(select(FinalArtifact.kind).where(FinalArtifact.final_model_id == final.id)))
    flops = session.scalars(select(Candidate.flops).where(Candidate.id == final.candidate_id)).one()
    jobs: list[Job] = []
    for precision, kind in TFLITE_ARTIFACTS.items():
        if kind not in kinds:
            continue
        row = BoardMeasurement(final_model_id=final.id, search_id=search.id, run_id=run.id, precision=precision,
                               flops=flops, status=MeasurementStatus.QUEUED, created_at=utcnow())
        session.add(row)
        session.flush()
        job = Job(JobKind.MEASURE, row.id, job_id_for(JobKind.MEASURE, row.id, 0))
        row.job_id = job.job_id
        jobs.append(job)
    return jobs


def claim_measurement(session: Session, job: Job, agent: str) -> MeasureTask | None:
    """queued → running for exactly one job; the file to measure, or ``None`` when the row is not this job's."""
    won = transition(session, BoardMeasurement, MeasurementStatus.RUNNING, BoardMeasurement.id == job.target_id,
                     BoardMeasurement.job_id == job.job_id, agent=agent, started_at=utcnow())
    if not won:
        return None
    row = session.get_one(BoardMeasurement, job.target_id)
    kind = TFLITE_ARTIFACTS[row.precision]
    content = session.scalars(select(FinalArtifact.content).where(
        FinalArtifact.final_model_id == row.final_model_id, FinalArtifact.kind == kind)).one()
    return MeasureTask(job=job, search_id=row.search_id, run_id=row.run_id, precision=row.precision,
                       file_name=ARTIFACT_FILES[kind].name, content=content)


def finish_measurement(session: Session, job: Job, outcome: CommandOutcome) -> list[Job]:
    """running → succeeded (the reading) or failed (the reason), once, for the job that owns the row."""
    values: dict[str, Any] = {"finished_at": utcnow(), "stderr": outcome.stderr or None}
    if outcome.reading is not None:
        to = MeasurementStatus.SUCCEEDED
        values |= {"error": None, **outcome.reading.model_dump()}
    else:
        to, values["error"] = MeasurementStatus.FAILED, outcome.error
    transition(session, BoardMeasurement, to, BoardMeasurement.id == job.target_id,
               BoardMeasurement.job_id == job.job_id, sources=[MeasurementStatus.RUNNING], **values)
    return []


def abandon_measurements(session: Session, started_before: datetime) -> list[int]:
    """running → failed for measurements claimed before ``started_before`` and never finished; their ids.

    A board agent that dies mid-measurement cannot finish it, and a measurement is not
    retried (the board may be in any state): past its job's timeout it is failed with the reason.
    """
    rows = session.execute(select(BoardMeasurement.id, BoardMeasurement.agent).where(
        BoardMeasurement.status == MeasurementStatus.RUNNING, BoardMeasurement.started_at < started_before)).all()
    ended = []
    for measurement_id, agent in rows:
        if transition(session, BoardMeasurement, MeasurementStatus.FAILED, BoardMeasurement.id == measurement_id,
                      sources=[MeasurementStatus.RUNNING], finished_at=utcnow(),
                      error=f"board agent {agent or '?'} took it and never recorded a result (it stopped, or its "
                            "command outlived the job's timeout)"):
            ended.append(measurement_id)
    return ended


def waiting_measurements(session: Session, queued_before: datetime) -> list[Job]:
    """The jobs of measurements queued since before ``queued_before`` (the reconciler re-enqueues lost ones)."""
    rows = session.execute(select(BoardMeasurement.id, BoardMeasurement.job_id).where(
        BoardMeasurement.status == MeasurementStatus.QUEUED, BoardMeasurement.created_at < queued_before)).all()
    return [Job(JobKind.MEASURE, mid, job_id) for mid, job_id in rows if job_id]
