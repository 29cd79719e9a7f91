"""`affnas board-agent --command CMD`: measures final models on a board wired to this machine.

It is an RQ worker on the board queue (``<queue>-measure``, :mod:`core.queueing`): for each
``measure`` job, :class:`MeasureWork` in the shared job loop (:mod:`core.job_runner`) claims
the measurement, writes the final model's ``.tflite`` from the store to a temporary file,
runs the team's command on it (:mod:`core.board`: the path as its last argument, one JSON
line ``{latency_s, ram_bytes, flash_bytes}`` out, at most ``--timeout`` seconds) and records
the reading or why there is none. It needs the database
and Redis only: no torch, no TensorFlow, no dataset. One agent per board: measurements
run one at a time.
"""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from core import job_runner
from core.board import CommandOutcome, run_command
from core.jobs import Job, JobKind, MeasureTask
from core.logs import configure_logging
from core.orchestrator import Orchestrator, build_orchestrator
from core.queue_loop import serve_queue
from core.queueing import get_measure_queue, get_redis
from core.settings import get_settings

log = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 600.0

RECORDED = "measurement recorded"
RECORDED_FAILURE = "failed measurement recorded"


@dataclass(frozen=True, slots=True)
class AgentConfig:
    argv: list[str]
    timeout_s: float
    name: str


_config: AgentConfig | None = None


def configure(argv: list[str], timeout_s: float, name: str | None) -> AgentConfig:
    """Set this process's board command before its first job."""
    global _config
    _config = AgentConfig(argv=argv, timeout_s=timeout_s, name=job_runner.worker_name(name))
    return _config


@lru_cache(maxsize=1)
def _orchestrator() -> Orchestrator:
    return build_orchestrator(get_settings())


def measure_model(measurement_id: int) -> str:
    """The ``measure`` job function: measure one final model file with the configured command."""
    where = "`affnas board-agent --command CMD`"
    job_id = job_runner.current_job_id(where)
    if _config is None:
        raise RuntimeError(f"a measure job runs inside {where}")
    return measure(_orchestrator(), _config, Job(JobKind.MEASURE, measurement_id, job_id))


def measure(orchestrator: Orchestrator, config: AgentConfig, job: Job) -> str:
    """Claim ``job``'s measurement, run the board command on its file, record the outcome once; a word on it."""
    return job_runner.run_job(MeasureWork(orchestrator, config), job, config.name)


@dataclass(frozen=True, slots=True)
class MeasureWork:
    """One measurement between claim and finish (:class:`core.job_runner.JobWork`): the board command on its file."""

    orchestrator: Orchestrator
    config: AgentConfig

    def claim(self, job: Job, worker: str) -> MeasureTask | None:
        return self.orchestrator.claim_measurement(job, worker)

    def work(self, task: MeasureTask) -> CommandOutcome:
        with tempfile.TemporaryDirectory(prefix="affnas-board-") as tmp:
            path = Path(tmp) / f"search-{task.search_id}-run-{task.run_id}-{task.file_name}"
            path.write_bytes(task.content)
            log.info("%s: measuring %s (%s, %d bytes)", task.job.job_id, path.name, task.precision,
                     len(task.content))
            return run_command(self.config.argv, path, self.config.timeout_s)

    def failed(self, task: MeasureTask, reason: str) -> CommandOutcome:
        return CommandOutcome(None, f"the board agent failed: {reason}", "")

    def finish(self, job: Job, outcome: CommandOutcome) -> str:
        self.orchestrator.finish_measurement(job, outcome)
        if outcome.reading is None:
            log.warning("%s: failed: %s", job.job_id, outcome.error)
            return RECORDED_FAILURE
        log.info("%s: %s", job.job_id, outcome.reading.model_dump())
        return RECORDED

    def fail(self, job: Job, reason: str) -> None:
        self.orchestrator.finish_measurement(job, CommandOutcome(None, reason, ""))


def run_agent(argv: list[str], *, timeout_s: float, name: str | None, burst: bool) -> int:
    """Take measurements from the board queue until stopped (or, with ``burst``, until it is empty)."""
    config = configure(argv, timeout_s, name)
    settings = get_settings()
    configure_logging()
    connection = get_redis(settings)
    return serve_queue(get_measure_queue(settings, connection), connection, name=config.name, burst=burst)
