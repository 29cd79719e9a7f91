"""Per-process state of a worker: settings, the orchestrator, its name, torch threads and the trainer."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from core.job_runner import worker_name
from core.orchestrator import Orchestrator, build_orchestrator
from core.settings import SIMULATED, Settings, get_settings, simulated_refusal
from worker.simulated import SimulatedTrainer
from worker.trainer import TorchTrainer, Trainer


@dataclass
class WorkerContext:
    settings: Settings
    orchestrator: Orchestrator
    worker_name: str
    threads: int
    trainer: Trainer


_overrides: dict[str, str | int] = {}


def configure(*, name: str | None = None, threads: int | None = None) -> None:
    """Set this process's worker name and torch threads before the first job runs."""
    if name is not None:
        _overrides["name"] = name
    if threads is not None:
        _overrides["threads"] = threads
    get_context.cache_clear()


@lru_cache(maxsize=1)
def get_context() -> WorkerContext:
    """The context every job of this process runs in (built on the first job)."""
    settings = get_settings()
    name = worker_name(str(_overrides["name"]) if "name" in _overrides else None)
    threads = int(_overrides.get("threads") or settings.torch_threads)
    return WorkerContext(settings=settings, orchestrator=build_orchestrator(settings), worker_name=name,
                         threads=threads, trainer=build_trainer(settings, threads))


class SimulatedNotAllowed(RuntimeError):
    """``AFFNAS_TRAINER=simulated`` without ``AFFNAS_ALLOW_SIMULATED=true``: no job of this process trains."""


def build_trainer(settings: Settings, threads: int) -> Trainer:
    """The trainer ``settings.trainer`` names; the simulated one only where ``settings.allow_simulated`` says so."""
    if settings.trainer == SIMULATED:
        refusal = simulated_refusal(settings)
        if refusal is not None:
            raise SimulatedNotAllowed(refusal)
        return SimulatedTrainer(seconds_per_gflop=settings.simulated_seconds_per_gflop,
                                datasets_dir=settings.datasets_dir)
    return TorchTrainer(cache_dir=settings.cache_dir, threads=threads)
