"""`affnas board-agent --command CMD`: measures final models on a board wired to this machine.

It is an RQ worker on the board queue (``<queue>-measure``, :mod:`core.queueing`): for each
``measure`` job it claims the measurement, writes the final model's ``.tflite`` from the
store to a temporary file, runs the team's command on it (:mod:`core.board`: the path as
its last argument, one JSON line ``{latency_s, ram_bytes, flash_bytes}`` out, at most
``--timeout`` seconds) and records the reading or why there is none. It needs the database
and Redis only: no torch, no TensorFlow, no dataset. One agent per board: measurements
run one at a time.
"""

from __future__ import annotations

import logging
import os
import socket
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from core.board import run_command
from core.jobs import Job, JobKind
from core.logs import configure_logging, log_context
from core.orchestrator import Orchestrator, build_orchestrator
from core.queue_loop import serve_queue
from core.queueing import get_measure_queue, get_redis
from core.settings import get_settings

log = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 600.0

NOT_CLAIMED = "not claimed: another agent owns this measurement, or it is finished"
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
    _config = AgentConfig(argv=argv, timeout_s=timeout_s, name=name or f"{socket.gethostname()}:{os.getpid()}")
    return _config


@lru_cache(maxsize=1)
def _orchestrator() -> Orchestrator:
    return build_orchestrator(get_settings())


def measure_model(measurement_id: int) -> str:
    """The ``measure`` job function: measure one final model file with the configured command."""
    from rq import get_current_job

    current = get_current_job()
    if current is None or _config is None:
        raise RuntimeError("a measure job runs inside `affnas board-agent --command CMD`")
    return measure(_orchestrator(), _config, Job(JobKind.MEASURE, measurement_id, str(current.id)))


def measure(orchestrator: Orchestrator, config: AgentConfig, job: Job) -> str:
    """Claim ``job``'s measurement, run the board command on its file, record the outcome once; a word on it."""
    with log_context(job_id=job.job_id):
        task = orchestrator.claim_measurement(job, config.name)
        if task is None:
            log.info("%s: not claimed", job.job_id)
            return NOT_CLAIMED
        with log_context(search_id=task.search_id, run_id=task.run_id), \
                tempfile.TemporaryDirectory(prefix="affnas-board-") as tmp:
            path = Path(tmp) / f"search-{task.search_id}-run-{task.run_id}-{task.file_name}"
            path.write_bytes(task.content)
            log.info("%s: measuring %s (%s, %d bytes)", job.job_id, path.name, task.precision, len(task.content))
            outcome = run_command(config.argv, path, config.timeout_s)
            orchestrator.finish_measurement(job, outcome)
            if outcome.reading is None:
                log.warning("%s: failed: %s", job.job_id, outcome.error)
                return RECORDED_FAILURE
            log.info("%s: %s", job.job_id, outcome.reading.model_dump())
            return RECORDED


def run_agent(argv: list[str], *, timeout_s: float, name: str | None, burst: bool) -> int:
    """Take measurements from the board queue until stopped (or, with ``burst``, until it is empty)."""
    config = configure(argv, timeout_s, name)
    settings = get_settings()
    configure_logging()
    connection = get_redis(settings)
    return serve_queue(get_measure_queue(settings, connection), connection, name=config.name, burst=burst)
