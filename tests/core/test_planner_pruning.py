"""Learning-curve pruning through the planner (a ``prune`` search), on PostgreSQL and SQLite.

A stand-in worker claims each child, beats after its epochs with an accuracy curve and
finishes it; the heartbeat's answer says when a child is pruned, and the finish records it.
"""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.db.models import Candidate, FinalModel, Generation, Run, Search
from core.jobs import EpochProgress, Job, JobKind, Liveness, StaleJob
from core.orchestrator import in_transaction
from core.planner.generations import _trained_with
from core.results import EvaluationResult
from server.store import Store
from tests.support.planning import claim, make_search, run_child, run_final

PRUNE = {"flops_multipliers": [1.0], "generations": 2, "children": 3, "epochs": 4, "prune": True}
"""Four epochs: a child may be pruned after its second or third (min_epochs(4) is 2)."""
TRAINED = [0.5, 0.6, 0.7, 0.75]  # gained at most 0.15 from epoch 2: the reference curve
HOPELESS = [0.1, 0.2]  # 0.2 + 0.15 + 0.02 < 0.75


def beat_with(factory: sessionmaker[Session], job: Job, search_id: int, curve: Sequence[float]) -> Liveness:
    progress = EpochProgress(len(curve), 1.0 / len(curve), tuple(curve))
    return in_transaction(factory, lambda s: planner.beat(s, job, search_id, progress))


def curve_result(curve: Sequence[float], prune_reason: str | None = None,
                 penalty: float | None = None) -> EvaluationResult:
    """A result of ``len(curve)`` epochs scored at its last (accuracy ``curve[-1]`` on every class)."""
    acc = curve[-1]
    return EvaluationResult(
        val_accuracy={"background": acc, "grasp": acc, "dont_grasp": acc, "mean": acc}, val_miou=acc,
        val_loss=1 - acc, penalty=1 - acc if penalty is None else penalty, epochs_run=len(curve),
        train_seconds=0.5 * len(curve), best_epoch=len(curve), n_train=10, prune_reason=prune_reason,
        history=[{"epoch": e, "train_loss": 1.0, "val_loss": 1 - a, "val_accuracy_mean": a}
                 for e, a in enumerate(curve, 1)])


def _start(store: Store, **changes: object) -> tuple[int, list[Job]]:
    search_id = make_search(store, **{**PRUNE, **changes})
    return search_id, in_transaction(store.session_factory, lambda s: planner.start_search(s, search_id))


def test_a_hopeless_curve_is_pruned_recorded_and_never_selected(store: Store) -> None:
    factory = store.session_factory
    search_id, (first, pruned, third) = _start(store)
    assert claim(factory, first) and claim(factory, pruned)
    assert beat_with(factory, pruned, search_id, HOPELESS).prune_reason is None  # no sibling fully trained: no best
    assert in_transaction(factory, lambda s: planner.finish(s, first, curve_result(TRAINED))) == []
    assert beat_with(factory, pruned, search_id, HOPELESS[:1]).prune_reason is None  # one epoch: too early
    answer = beat_with(factory, pruned, search_id, HOPELESS)
    assert answer.owned and not answer.cancelled and not answer.should_stop
    reason = answer.prune_reason
    assert reason is not None and "after epoch 2 of 4" in reason and "best, 0.750" in reason, reason
    # the lowest penalty of the generation, yet pruned: it may not be selected
    result = curve_result(HOPELESS, reason, penalty=0.01)
    assert in_transaction(factory, lambda s: planner.finish(s, pruned, result)) == []
    assert claim(factory, third)
    assert beat_with(factory, third, search_id, [0.6, 0.7]).prune_reason is None  # it may still get there
    result = curve_result([0.6, 0.7, 0.72, 0.74])
    second_generation = in_transaction(factory, lambda s: planner.finish(s, third, result))
    assert len(second_generation) == 3  # the pruned child counted as done for its generation
    with factory() as s:
        row = s.get_one(Candidate, pruned.target_id)
        assert (row.status, row.prune_reason, row.fully_trained) == ("succeeded", reason, False)
        assert (row.epochs_run, row.images_trained, row.penalty) == (2, 20, 0.01)  # only the epochs it trained
        assert [r["val_accuracy_mean"] for r in row.history or []] == HOPELESS
        generation = s.scalars(select(Generation).where(Generation.index == 1, Generation.run_id == row.run_id)).one()
        run = s.get_one(Run, row.run_id)
        assert generation.selected_candidate_id == run.parent_candidate_id == run.best_candidate_id == first.target_id
        assert _trained_with(s, [row.cache_key or ""], s.get_one(Search, search_id)) == {}  # never a cache source
        assert s.get_one(Candidate, first.target_id).prune_reason is None
    for job in second_generation:
        run_child(factory, job, 0.5)
    with factory() as s:
        final = s.scalars(select(FinalModel)).one()
        assert final.candidate_id == first.target_id
    run_final(factory, Job(JobKind.FINAL, final.id, final.job_id or ""))
    with factory() as s:
        assert s.get_one(Run, run.id).status == "succeeded"


def test_a_search_without_prune_never_prunes(store: Store) -> None:
    factory = store.session_factory
    search_id, (first, hopeless, _) = _start(store, prune=False)
    assert claim(factory, first) and claim(factory, hopeless)
    in_transaction(factory, lambda s: planner.finish(s, first, curve_result(TRAINED)))
    assert beat_with(factory, hopeless, search_id, HOPELESS).prune_reason is None


def test_a_stale_jobs_beat_prunes_nothing_and_its_retry_is_judged_afresh(store: Store) -> None:
    factory = store.session_factory
    search_id, (first, child, _) = _start(store)
    assert claim(factory, first) and claim(factory, child)
    in_transaction(factory, lambda s: planner.finish(s, first, curve_result(TRAINED)))
    stale = StaleJob(child, attempts=0, worker="test-worker", search_id=search_id)
    (retry,) = in_transaction(factory, lambda s: planner.retry_stale(s, stale))
    lost = beat_with(factory, child, search_id, HOPELESS)
    assert (lost.owned, lost.prune_reason) == (False, None)
    assert claim(factory, retry)
    assert beat_with(factory, retry, search_id, HOPELESS[:1]).prune_reason is None  # its own curve, from epoch 1
    assert beat_with(factory, retry, search_id, HOPELESS).prune_reason is not None
    cancelled_search = in_transaction(factory, lambda s: planner.cancel_search(s, search_id))
    assert cancelled_search is not None
    after_cancel = beat_with(factory, retry, search_id, HOPELESS)
    assert after_cancel.cancelled and after_cancel.prune_reason is None  # the cancel, not a prune, stops it


def _cheaper_and_dearer(store: Store, search_id: int, jobs: list[Job]) -> tuple[Job, Job]:
    """Two children of the search, the first faster than the second and no larger in arena."""
    with store.session_factory() as s:
        rows = [s.get_one(Candidate, j.target_id) for j in jobs]
    pairs = [(cheap, dear) for cheap in rows for dear in rows
             if cheap.predicted_latency_s < dear.predicted_latency_s
             and (cheap.predicted_arena_bytes or 0) <= (dear.predicted_arena_bytes or 0)]
    assert pairs, "the pareto search's first children should include one cheaper than another in latency and arena"
    by_id = {j.target_id: j for j in jobs}
    return by_id[pairs[0][0].id], by_id[pairs[0][1].id]


def test_under_pareto_a_child_is_held_only_to_siblings_no_costlier_than_it(store: Store) -> None:
    factory = store.session_factory
    search_id, jobs = _start(store, objective="pareto", generations=1)
    cheap, dear = _cheaper_and_dearer(store, search_id, jobs)
    assert claim(factory, cheap) and claim(factory, dear)
    in_transaction(factory, lambda s: planner.finish(s, dear, curve_result(TRAINED)))
    # cheaper than the best: it may be on the front, whatever its accuracy
    assert beat_with(factory, cheap, search_id, HOPELESS).prune_reason is None
    # the same children again (another recipe: none cached), the cheaper one trained first: the dearer one is held
    # to it, and cannot reach the front
    search_id, jobs = _start(store, objective="pareto", generations=1, epochs=5)
    cheap, dear = _cheaper_and_dearer(store, search_id, jobs)
    assert claim(factory, cheap) and claim(factory, dear)
    in_transaction(factory, lambda s: planner.finish(s, cheap, curve_result(TRAINED)))
    assert beat_with(factory, dear, search_id, HOPELESS).prune_reason is not None
