"""Successive halving and weight inheritance through the planner, on PostgreSQL and SQLite.

A stand-in worker (:func:`_train`) answers every claimed child with a result for the
epochs its task asks for, whose penalty falls with the epochs, and, when asked, a
checkpoint that names the child and its epochs; so the tests can follow which checkpoint
each job was handed.
"""

from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.db.models import Candidate, CandidateCheckpoint, Generation, Run, Search
from core.db.types import utcnow
from core.jobs import Job, JobKind, TrainingTask
from core.orchestrator import in_transaction
from core.results import EvaluationResult, Failure
from core.states import CandidateStatus, SearchStatus
from server.store import Store
from tests.support.planning import make_search, run_final

HALVING = {"fidelity": "halving", "eta": 2, "children": 4, "epochs": 8, "generations": 2,
           "flops_multipliers": [1.0]}
"""Rungs of 2, 4 and 8 epochs: four children start, two go on, one is trained in full."""


def _penalty(task: TrainingTask) -> float:
    """Lower with more epochs; otherwise a function of the genome (its hash)."""
    epochs = task.epochs or task.recipe.epochs
    return int(task.genome.hash()[:8], 16) / 2**32 / epochs


def _result(task: TrainingTask, epochs: int) -> EvaluationResult:
    p = _penalty(task)
    acc = {"background": 1 - p, "grasp": 1 - p, "dont_grasp": 1 - p, "mean": 1 - p}
    return EvaluationResult(
        val_accuracy=acc, val_miou=1 - p, val_loss=p, penalty=p, epochs_run=epochs, train_seconds=epochs * 0.5,
        n_train=10, inherited=({"parent_candidate_id": task.parent.candidate_id, "tensors": 1, "tensors_total": 2,
                                "params": 5, "params_total": 9, "fresh_layers": ["head.cbr.0"]}
                               if task.parent is not None else None),
        checkpoint=f"{task.job.target_id}@{epochs}".encode() if task.keep_checkpoint else None,
    )


def _train(factory: sessionmaker[Session], job: Job, tasks: list[TrainingTask]) -> list[Job]:
    task = in_transaction(factory, lambda s: planner.claim(s, job, "stand-in"))
    assert task is not None, job
    tasks.append(task)
    result = _result(task, task.epochs or task.recipe.epochs)
    return in_transaction(factory, lambda s: planner.finish(s, job, result))


def _drive(store: Store, search_id: int) -> list[TrainingTask]:
    """Every job to the end, as workers would; the tasks the children were handed, in order."""
    factory = store.session_factory
    jobs, tasks = in_transaction(factory, lambda s: planner.start_search(s, search_id)), []
    while jobs:
        job = jobs.pop(0)
        jobs += _train(factory, job, tasks) if job.kind is JobKind.TRAIN else run_final(factory, job)
    return tasks


def _slotted(session: Session, search_id: int) -> list[Candidate]:
    return list(session.scalars(select(Candidate).where(Candidate.search_id == search_id,
                                                        Candidate.slot.is_not(None))
                                .order_by(Candidate.generation, Candidate.slot)))


def test_each_rung_continues_the_best_half_and_only_the_fully_trained_lead(store: Store) -> None:
    sid = make_search(store, **HALVING)
    tasks = _drive(store, sid)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        run = s.scalars(select(Run).where(Run.search_id == sid)).one()
        children = _slotted(s, sid)
        for index in (1, 2):
            generation = s.scalars(select(Generation).where(Generation.run_id == run.id,
                                                            Generation.index == index)).one()
            mine = [c for c in children if c.generation == index]
            assert sorted(c.rung for c in mine) == [0, 0, 1, 2] and generation.rung == 2
            assert sorted(c.epochs_run for c in mine) == [2, 2, 4, 8]
            assert [c.epochs_target for c in mine if c.rung == 2] == [8]
            assert all(c.status == CandidateStatus.SUCCEEDED for c in mine)
            [full] = [c for c in mine if c.fully_trained]
            assert full.rung == 2 and generation.selected_candidate_id == full.id
            # the two that went on from rung 0 were its best two, and the best of them went on again
            rung0 = sorted(mine, key=lambda c: int(c.hash[:8], 16))
            assert {c.rung for c in rung0[:2]} == {1, 2} and rung0[0].rung == 2
        assert s.get_one(Candidate, run.best_candidate_id).fully_trained
        # checkpoints are gone once a generation closed: nothing inherits them
        assert s.scalars(select(CandidateCheckpoint)).all() == []
        budget = sum(c.images_trained or 0 for c in children)
    assert budget == 10 * (2 + 2 + 4 + 8) * 2  # images × epochs, each epoch counted once
    # rung 0 from scratch, every later rung from the child's own checkpoint of the rung before
    for task in tasks:
        assert task.keep_checkpoint and task.parent is None
        if task.rung == 0:
            assert task.resume is None and task.epochs == 2
        else:
            assert task.resume == f"{task.job.target_id}@{task.epochs // 2}".encode()
            assert task.job.job_id == f"affnas-cand-{task.job.target_id}-r{task.rung}-a0"


def test_a_dead_workers_later_rung_is_retried_from_the_same_checkpoint(store: Store) -> None:
    sid = make_search(store, **{**HALVING, "generations": 1})
    factory = store.session_factory
    jobs, tasks = in_transaction(factory, lambda s: planner.start_search(s, sid)), []
    for job in jobs:
        promoted = _train(factory, job, tasks)
    assert len(promoted) == 2 and all("-r1-" in job.job_id for job in promoted)
    lost = promoted[0]
    assert in_transaction(factory, lambda s: planner.claim(s, lost, "doomed")) is not None  # then it dies
    with factory() as s:
        s.execute(Candidate.__table__.update().where(Candidate.id == lost.target_id)
                  .values(heartbeat_at=utcnow() - timedelta(hours=1)))
        s.commit()
    [stale] = in_transaction(factory, lambda s: planner.stale_jobs(s, utcnow() - timedelta(minutes=5)))
    [retry] = in_transaction(factory, lambda s: planner.retry_stale(s, stale))
    assert retry.job_id == f"affnas-cand-{lost.target_id}-r1-a1"
    with factory() as s:
        row = s.get_one(Candidate, lost.target_id)
        assert (row.status, row.rung, row.epochs_target, row.attempts) == (CandidateStatus.QUEUED, 1, 4, 1)
    rest = _train(factory, retry, tasks) + _train(factory, promoted[1], tasks)
    assert tasks[-2].resume == f"{lost.target_id}@2".encode()  # the retry resumed from rung 0's checkpoint
    assert len(rest) == 1 and "-r2-" in rest[0].job_id
    final = _train(factory, rest[0], tasks)
    assert [job.kind for job in final] == [JobKind.FINAL]


def test_an_identical_halving_search_reuses_only_fully_trained_results(store: Store) -> None:
    first = make_search(store, **{**HALVING, "generations": 1})
    _drive(store, first)
    second = make_search(store, **{**HALVING, "generations": 1})
    tasks = _drive(store, second)
    with store.session_factory() as s:
        children = _slotted(s, second)
    [cached] = [c for c in children if c.status == CandidateStatus.CACHED]
    assert cached.fully_trained and cached.rung is None and cached.epochs_run == 8
    # the other three were stopped at a lower rung the first time: trained again (and stopped again)
    assert len({t.job.target_id for t in tasks}) == 3


def test_children_inherit_their_trained_parent_and_record_it(store: Store) -> None:
    sid = make_search(store, inherit=True, children=3, epochs=2, generations=3, flops_multipliers=[1.0])
    tasks = _drive(store, sid)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        children = _slotted(s, sid)
        selected = {g.index: g.selected_candidate_id for g in s.scalars(select(Generation))}
        kept = set(s.scalars(select(CandidateCheckpoint.candidate_id)))
    by_id = {c.id: c for c in children}
    assert all(task.keep_checkpoint and task.resume is None for task in tasks)
    # generation 1 mutates the untrained start genome: fresh weights
    assert all(t.parent is None for t in tasks if by_id[t.job.target_id].generation == 1)
    later = [t for t in tasks if by_id[t.job.target_id].generation > 1]
    assert later and all(t.parent is not None for t in later)
    for task in later:
        child = by_id[task.job.target_id]
        assert task.parent is not None and task.parent.candidate_id == selected[child.generation - 1]
        assert task.parent.checkpoint == f"{task.parent.candidate_id}@2".encode()
        assert child.inherited is not None and child.inherited["parent_candidate_id"] == task.parent.candidate_id
    assert {c.id for c in children if c.status == CandidateStatus.SUCCEEDED} <= kept  # kept: inheritable


def test_inheriting_children_do_not_share_results_with_fresh_ones(store: Store) -> None:
    fresh = make_search(store, children=3, epochs=2, generations=2, flops_multipliers=[1.0])
    inheriting = make_search(store, inherit=True, children=3, epochs=2, generations=2, flops_multipliers=[1.0])
    with store.session_factory() as s:
        for sid in (fresh, inheriting):
            in_transaction(store.session_factory, lambda s2, sid=sid: planner.start_search(s2, sid))
        keys = {sid: {c.canonical: c.cache_key for c in _slotted(s, sid)} for sid in (fresh, inheriting)}
    shared = set(keys[fresh]) & set(keys[inheriting])
    assert shared and all(keys[fresh][g] != keys[inheriting][g] for g in shared)


@pytest.mark.parametrize("changes", [{"strategy": "aging", "population": 3}, {"strategy": "random"}])
def test_halving_works_with_every_strategy(store: Store, changes: dict) -> None:
    sid = make_search(store, **{**HALVING, **changes, "generations": 3})
    _drive(store, sid)
    with store.session_factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        children = _slotted(s, sid)
        parents = {c.parent_candidate_id for c in children if c.parent_candidate_id is not None}
    assert all(by.fully_trained for by in children if by.id in parents)  # tournaments draw fully trained ones


def test_a_generation_whose_promoted_children_fail_says_none_was_fully_trained(store: Store) -> None:
    sid = make_search(store, **{**HALVING, "generations": 1})
    factory = store.session_factory
    jobs, tasks = in_transaction(factory, lambda s: planner.start_search(s, sid)), []
    promoted = [job for first in jobs for job in _train(factory, first, tasks)]
    for job in promoted:
        assert in_transaction(factory, lambda s, job=job: planner.claim(s, job, "stand-in")) is not None
        assert in_transaction(factory, lambda s, job=job: planner.finish(s, job, Failure("out of memory"))) == []
    with factory() as s:
        run = s.scalars(select(Run).where(Run.search_id == sid)).one()
        assert run.status == SearchStatus.FAILED
        assert run.error == ("generation 1: no child was fully trained (2 stopped at a lower rung; those that went "
                             "on failed: out of memory)")
