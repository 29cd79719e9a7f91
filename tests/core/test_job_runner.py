"""The shared claim → work → finish loop, driven by a small in-memory kind of job.

The real kinds run through it in tests/worker/test_tasks.py (training, against the real
store) and tests/board_agent/test_agent.py (measuring, in a real agent process); this
covers each branch of the loop once, whatever the kind.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass, field

import pytest
from redis.exceptions import ConnectionError as RedisConnectionError

from core import job_runner
from core.jobs import Job, JobKind


@dataclass(frozen=True)
class Task:
    search_id: int
    run_id: int


@dataclass
class Ledger:
    """A kind of job whose rows are a dict: what it claimed, recorded and failed."""

    owner: dict[int, str | None] = field(default_factory=lambda: {1: None})
    recorded: list[tuple[str, str]] = field(default_factory=list)
    failed_with: list[str] = field(default_factory=list)
    work_raises: BaseException | None = None
    finish_raises: BaseException | None = None

    def claim(self, job: Job, worker: str) -> Task | None:
        if self.owner.get(job.target_id, "gone") is not None:
            return None
        self.owner[job.target_id] = worker
        return Task(search_id=7, run_id=8)

    def work(self, task: Task) -> str:
        if self.work_raises is not None:
            raise self.work_raises
        return "42"

    def failed(self, task: Task, reason: str) -> str:
        return f"failed: {reason}"

    def finish(self, job: Job, outcome: str) -> str:
        if self.finish_raises is not None:
            raise self.finish_raises
        self.recorded.append((job.job_id, outcome))
        return "recorded"

    def fail(self, job: Job, reason: str) -> None:
        self.failed_with.append(reason)


JOB = Job(JobKind.TRAIN, 1, "affnas-cand-1-a0")


def test_a_claimed_job_is_worked_and_recorded_once():
    ledger = Ledger()
    assert job_runner.run_job(ledger, JOB, "w1") == "recorded"
    assert ledger.owner == {1: "w1"} and ledger.recorded == [(JOB.job_id, "42")]
    assert job_runner.run_job(ledger, JOB, "w2") == job_runner.NOT_CLAIMED
    assert ledger.owner == {1: "w1"} and len(ledger.recorded) == 1


def test_work_that_raises_records_the_failure_it_names():
    ledger = Ledger(work_raises=ValueError("bad genome"))
    assert job_runner.run_job(ledger, JOB, "w1") == "recorded"
    assert ledger.recorded == [(JOB.job_id, "failed: ValueError: bad genome")]


def test_a_lost_job_records_nothing():
    ledger = Ledger(work_raises=job_runner.JobLost())
    assert job_runner.run_job(ledger, JOB, "w1") == job_runner.LOST
    assert ledger.recorded == [] and ledger.failed_with == []


def test_an_outcome_that_cannot_be_recorded_fails_the_job():
    ledger = Ledger(finish_raises=OverflowError("integer out of range"))
    assert job_runner.run_job(ledger, JOB, "w1") == job_runner.RECORDING_FAILED
    assert ledger.failed_with == ["recording its outcome failed: OverflowError: integer out of range"]


def test_an_outage_while_recording_is_left_to_the_reconciler():
    ledger = Ledger(finish_raises=RedisConnectionError("connection refused"))
    with pytest.raises(RedisConnectionError):
        job_runner.run_job(ledger, JOB, "w1")
    assert ledger.failed_with == []


def test_a_worker_is_named_by_host_and_pid_unless_named():
    assert job_runner.worker_name() == f"{socket.gethostname()}:{os.getpid()}"
    assert job_runner.worker_name("") == job_runner.worker_name()
    assert job_runner.worker_name("lab-bench-1") == "lab-bench-1"


def test_a_job_function_outside_rq_says_where_it_runs():
    with pytest.raises(RuntimeError, match="inside `affnas worker`"):
        job_runner.current_job_id("`affnas worker`")
