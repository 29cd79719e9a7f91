"""Per-process state of a worker: settings, the orchestrator, its name, torch threads and the trainer."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from core.job_runner import worker_name
from core.orchestrator import Orchestrator, build_orchestrator
from core.settings import Settings, get_settings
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
                         threads=threads, trainer=TorchTrainer(cache_dir=settings.cache_dir, threads=threads))
