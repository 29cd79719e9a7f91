"""The cost benchmark's in-process worker: :func:`benchmarks.inprocess.drive`, plus the worker's epoch heartbeat.

A ``prune`` search stops a child through its worker's heartbeat: after every epoch the worker reports the epoch, the
loss and the learning curve so far (:class:`core.jobs.EpochProgress`), the planner's :func:`core.planner.beat`
answers whether the child is pruned, and training stops there, keeping the result of the epochs it trained
(``should_prune``). :func:`drive` does the same for every child it trains, as :class:`worker.tasks.Heartbeat` does
(the beat of every epoch; no timer beats, nothing to keep alive in-process), so learning-curve pruning acts here as
it does under RQ. Children are trained one at a time in the order the planner hands them out, so a child is judged
against the siblings trained before it. Where the planner has no epoch progress (a tree before pruning), the
children train as :func:`benchmarks.inprocess.drive` trains them.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from functools import partial
from typing import Any


def epoch_heartbeat(factory: Any, task: Any) -> tuple[Callable[..., None], Callable[[], str | None]]:
    """The worker's epoch callback for ``task`` and its pruning question: each epoch beats with the curve so far;
    the planner's answer is kept for the question."""
    from core import jobs, planner
    from core.orchestrator import in_transaction

    progress_type: Any = getattr(jobs, "EpochProgress", None)
    beat: Any = planner.beat
    curve: list[float | None] = []
    answer: dict[str, str | None] = {"reason": None}

    def on_epoch(epoch: int, loss: float, val_accuracy: float | None = None, *_: Any) -> None:
        if progress_type is None:
            return
        del curve[epoch - 1:]  # the curve by epoch (a resumed rung's earlier epochs are unknown here)
        curve.extend([None] * (epoch - 1 - len(curve)))
        curve.append(val_accuracy)
        progress = progress_type(epoch, loss, tuple(curve))
        liveness = in_transaction(factory, lambda s: beat(s, task.job, task.search_id, progress))
        reason = getattr(liveness, "prune_reason", None)
        if reason is not None:
            answer["reason"] = reason

    return on_epoch, lambda: answer["reason"]


def drive(factory: Any, search_id: int, trainer: Any) -> None:
    """Start the search and train every child it hands out with ``trainer`` under :func:`epoch_heartbeat`, until no
    job is left (final trainings are not run)."""
    from core import planner
    from core.jobs import JobKind
    from core.orchestrator import in_transaction

    prunes = "should_prune" in inspect.signature(trainer.train_child).parameters
    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    while jobs:
        job = jobs.pop(0)
        if job.kind is not JobKind.TRAIN:
            continue
        task = in_transaction(factory, partial(planner.claim, job=job, worker="bench"))
        assert task is not None, job
        on_epoch, should_prune = epoch_heartbeat(factory, task)
        if prunes:
            result = trainer.train_child(task, on_epoch, lambda: False, should_prune)
        else:
            result = trainer.train_child(task, on_epoch, lambda: False)
        jobs += in_transaction(factory, partial(planner.finish, job=job, outcome=result))
