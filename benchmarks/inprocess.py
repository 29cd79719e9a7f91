"""What the in-process search benchmarks share: a search through the planner on a SQLite store of its own, its
jobs run by the worker's trainer, and a results file that says how it was made.

:func:`open_store` makes the store (migrated, with a team); :func:`drive` hands the search's jobs
to :class:`worker.trainer.TorchTrainer` as a worker would (claim, train, finish), in-process
instead of through RQ: every child, and, where asked, every run's final training (the
worker's own :meth:`~worker.trainer.TorchTrainer.train_final`: training, ONNX and TFLite
exports, TensorFlow Lite Micro's measurement). :func:`provenance` is the command line, the
machine and the commit; :func:`write_results` writes a record whole and JSON-safe.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def clean(value: Any) -> Any:
    """JSON-safe copy: ``nan`` and infinities become ``None``."""
    if isinstance(value, float) and (value != value or value in (float("inf"), float("-inf"))):
        return None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    return value


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False).stdout.strip()


def provenance(module: str) -> dict[str, Any]:
    """The command line (``python -m module ...``), the machine and the commit of this benchmark run."""
    return {
        "command": ["python", "-m", module, *sys.argv[1:]],
        "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "commit": _git("rev-parse", "HEAD"), "dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_average_at_start": list(os.getloadavg())},
    }


def write_results(path: Path, record: dict[str, Any]) -> None:
    """Write ``record`` to ``path`` whole (a temporary file, then a rename: a reader never sees half of it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(clean(record), indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


def open_store(data: Path) -> tuple[Any, int]:
    """A migrated SQLite store in ``data`` (created) and the id of its one team."""
    from core.db.migrate import upgrade
    from core.db.session import session_factory_for
    from core.settings import Settings
    from server.store import Store

    settings = Settings(data_dir=data, database_url=f"sqlite:///{data / 'bench.sqlite3'}", redis_url="redis://unused")
    data.mkdir(parents=True, exist_ok=True)
    upgrade(settings.resolved_database_url)
    store = Store(session_factory_for(settings))
    team, _ = store.create_team("bench")
    return store, team.id


def drive(factory: Any, search_id: int, trainer: Any, finals: Path | None = None) -> None:
    """Start the search and run every job it hands out with ``trainer``, as a worker would, until none is left.

    ``finals``: where the final trainings write their files (``search-<id>/run-<id>`` under it, as
    :func:`worker.tasks.artifacts_dir` lays them out); ``None``: final trainings are not run.
    """
    from core import planner
    from core.jobs import JobKind
    from core.orchestrator import in_transaction

    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    while jobs:
        job = jobs.pop(0)
        if job.kind not in (JobKind.TRAIN, JobKind.FINAL) or (job.kind is JobKind.FINAL and finals is None):
            continue
        task = in_transaction(factory, partial(planner.claim, job=job, worker="bench"))
        assert task is not None, job
        if job.kind is JobKind.TRAIN:
            result = trainer.train_child(task, lambda epoch, loss: None, lambda: False)
        else:
            assert finals is not None
            out_dir = finals / f"search-{task.search_id}" / f"run-{task.run_id}"
            result = trainer.train_final(task, out_dir, lambda epoch, loss: None, lambda: False)
        jobs += in_transaction(factory, partial(planner.finish, job=job, outcome=result))
