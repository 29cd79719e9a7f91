"""A pareto search through the planner, on PostgreSQL and SQLite: one run, NSGA-II, promotion by Pareto rank under
halving, and final_front final trainings spread along latency, each its own job.

The stand-in worker (:func:`_result`) gives each child a penalty that falls with its Flops (a
larger network is more accurate) and with the epochs it trained, so error and latency pull
against each other as in a real search and the front has many members.
"""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.db.models import Candidate, FinalModel, Generation, Run, Search
from core.db.types import utcnow
from core.jobs import Job, JobKind, TrainingTask
from core.orchestrator import in_transaction
from core.results import EvaluationResult, Failure
from core.states import CandidateStatus, FinalStatus, RunStatus, SearchStatus
from search_space.devices import flops_threshold
from search_space.genome import Genome
from search_space.objectives import OBJECTIVES, PARETO, THRESHOLD, Contender
from search_space.pareto import Objectives, front_spread, non_dominated
from search_space.strategies import Member, nsga2_population
from server.store import Store
from tests.support.planning import make_search, run_final, stand_in_final

PARETO_SEARCH = {"objective": "pareto", "flops_multipliers": [0.25, 1.0, 0.5], "generations": 4, "children": 4,
                 "population": 4, "final_front": 3, "constraints": ["latency"]}
pareto, threshold = OBJECTIVES.get(PARETO), OBJECTIVES.get(THRESHOLD)


def _result(task: TrainingTask, flops: int) -> EvaluationResult:
    """A penalty that falls with Flops and epochs, with a little of the genome's hash so no two are equal."""
    epochs = task.epochs or task.recipe.epochs
    noise = int(task.genome.hash()[:6], 16) / 2**24 * 0.05
    p = (0.9 / (1 + flops / 2e6) + noise) * (1 + 1 / epochs)
    acc = {"background": 1 - p, "grasp": 1 - p, "dont_grasp": 1 - p, "mean": 1 - p}
    return EvaluationResult(val_accuracy=acc, val_miou=1 - p, val_loss=p, penalty=p, epochs_run=epochs,
                            train_seconds=0.5, n_train=10,
                            checkpoint=f"{task.job.target_id}@{epochs}".encode() if task.keep_checkpoint else None)


def _train(factory: sessionmaker[Session], job: Job, seen: list[tuple[int, int, float]]) -> list[Job]:
    """Claim and finish one child as a worker would; ``seen`` gets (candidate, rung, penalty) of what it reported."""
    task = in_transaction(factory, lambda s: planner.claim(s, job, "stand-in"))
    assert task is not None, job
    with factory() as s:
        flops = s.get_one(Candidate, job.target_id).flops
    result = _result(task, flops)
    seen.append((job.target_id, task.rung, result.penalty))
    return in_transaction(factory, lambda s: planner.finish(s, job, result))


def _children(store: Store, search_id: int, seen: list[tuple[int, int, float]] | None = None) -> list[Job]:
    """Every child's job to the end of the generations; the final trainings' jobs, not run."""
    factory = store.session_factory
    jobs = in_transaction(factory, lambda s: planner.start_search(s, search_id))
    finals: list[Job] = []
    seen = [] if seen is None else seen
    while jobs:
        job = jobs.pop(0)
        if job.kind is JobKind.TRAIN:
            jobs += _train(factory, job, seen)
        else:
            finals.append(job)
    return finals


def _objectives(c: Candidate, penalty: float | None = None) -> Objectives:
    return Objectives(c.penalty if penalty is None else penalty, c.predicted_latency_s, c.predicted_arena_bytes or 0)


def _trained(session: Session, run_id: int) -> list[Candidate]:
    return list(session.scalars(select(Candidate).where(
        Candidate.run_id == run_id, Candidate.status.in_([CandidateStatus.SUCCEEDED, CandidateStatus.CACHED]),
        Candidate.fully_trained.is_(True)).order_by(Candidate.generation, Candidate.slot, Candidate.id)))


def _contenders(candidates: list[Candidate]) -> list[Contender]:
    return [Contender(c.id, _objectives(c), c.slot or 0) for c in candidates]


def test_a_pareto_search_is_one_run_under_the_largest_multiplier_evolved_by_nsga2(store: Store) -> None:
    sid = make_search(store, **PARETO_SEARCH)
    _children(store, sid)
    with store.session_factory() as s:
        search = s.get_one(Search, sid)
        assert (search.objective, search.strategy, search.strategy_params) == (
            "pareto", "nsga2", {"population": 4, "final_front": 3})
        [run] = s.scalars(select(Run).where(Run.search_id == sid)).all()
        assert (run.multiplier, run.flops_threshold, run.generation) == (1.0, flops_threshold(1.0), 4)
        trained = _trained(s, run.id)
        for index in range(1, 5):
            children = [c for c in s.scalars(select(Candidate).where(
                Candidate.run_id == run.id, Candidate.generation == index, Candidate.slot.is_not(None)))]
            before = [c for c in trained if c.generation < index]
            members = [Member(c.id, Genome.from_dict(c.genome), c.penalty or 0.0, i, c.generation, _objectives(c))
                       for i, c in enumerate(before)]
            if len(before) < 4:  # the initial population: samples of the space
                assert {c.parent_candidate_id for c in children} == {None}, index
            else:  # each child a mutation of a member of NSGA-II's population
                population = {m.id for m in nsga2_population(members, 4)}
                assert {c.parent_candidate_id for c in children} <= population, index
            generation = s.scalars(select(Generation).where(Generation.run_id == run.id,
                                                            Generation.index == index)).one()
            mine = [c for c in children if c.status == CandidateStatus.SUCCEEDED]
            assert generation.selected_candidate_id == pareto.ranked(_contenders(mine))[0]
        assert run.best_candidate_id == pareto.ranked(_contenders(trained))[0]


def test_a_rung_promotes_by_pareto_rank_then_crowding(store: Store) -> None:
    sid = make_search(store, **{**PARETO_SEARCH, "fidelity": "halving", "eta": 2, "epochs": 8, "children": 6,
                                "generations": 3, "inherit": True})
    seen: list[tuple[int, int, float]] = []
    _children(store, sid, seen)
    at = {(candidate, rung): penalty for candidate, rung, penalty in seen}
    differs = False
    with store.session_factory() as s:
        [run] = s.scalars(select(Run).where(Run.search_id == sid)).all()
        rows = {c.id: c for c in s.scalars(select(Candidate).where(Candidate.run_id == run.id))}
        for rung in (0, 1):
            for index in range(1, 4):
                started = [c for c in rows.values() if c.generation == index and c.slot is not None
                           and (c.id, rung) in at]
                field = [Contender(c.id, _objectives(c, at[(c.id, rung)]), c.slot or 0) for c in started]
                went_on = {c.id for c in started if (c.id, rung + 1) in at}
                assert went_on == set(pareto.promoted(field, len(started), 2)), (rung, index)
                differs = differs or went_on != set(threshold.promoted(field, len(started), 2))
        assert s.get_one(Search, sid).status == SearchStatus.RUNNING  # its finals are queued
    assert differs, "the rungs promoted as the lowest penalties would: no trade-off was ever kept"


def test_final_front_members_spread_along_latency_each_get_a_final_training(store: Store) -> None:
    sid = make_search(store, **PARETO_SEARCH)
    finals = _children(store, sid)
    factory = store.session_factory
    with factory() as s:
        [run] = s.scalars(select(Run).where(Run.search_id == sid)).all()
        trained = _trained(s, run.id)
        field = _contenders(trained)
        rows = s.scalars(select(FinalModel).where(FinalModel.run_id == run.id).order_by(FinalModel.id)).all()
    front = [trained[i] for i in non_dominated([c.objectives.point for c in field])]
    assert len(front) > 3, "the stand-in results trade error for latency: the front has more members than finals"
    spread = {front[i].id for i in front_spread([_objectives(c).point for c in front], 3)}
    by_latency = sorted(front, key=lambda c: c.predicted_latency_s)
    assert {by_latency[0].id, by_latency[-1].id} < spread  # the fastest, the slowest and one between
    assert {r.candidate_id for r in rows} == spread == set(pareto.finalists(field, {"final_front": 3}))
    position = {cid: i for i, cid in enumerate(pareto.ranked(field))}
    assert [r.candidate_id for r in rows] == sorted(spread, key=position.__getitem__)  # best-ranked first
    assert [(j.kind, j.target_id, j.job_id) for j in finals] == [
        (JobKind.FINAL, r.id, f"affnas-final-{r.id}-a0") for r in rows]
    assert all(r.status == FinalStatus.QUEUED and r.job_id == j.job_id for r, j in zip(rows, finals, strict=True))
    for job in finals[:-1]:  # the run waits for every final training
        run_final(factory, job)
        with factory() as s:
            assert s.get_one(Run, run.id).status == RunStatus.RUNNING
    run_final(factory, finals[-1])
    with factory() as s:
        assert s.get_one(Run, run.id).status == RunStatus.SUCCEEDED
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED
        claimed = s.scalars(select(FinalModel.worker).where(FinalModel.run_id == run.id)).all()
    assert claimed == ["test-worker"] * 3


def test_a_failed_final_training_fails_the_run_once_the_others_have_ended(store: Store) -> None:
    sid = make_search(store, **PARETO_SEARCH)
    first, second, third = _children(store, sid)
    factory = store.session_factory
    for job, outcome in ((first, None), (second, Failure("out of memory"))):
        assert in_transaction(factory, lambda s, job=job: planner.claim(s, job, "w")) is not None
        if outcome is None:
            in_transaction(factory, lambda s, job=job: planner.finish(s, job, stand_in_final()))
        else:
            in_transaction(factory, lambda s, job=job, outcome=outcome: planner.finish(s, job, outcome))
    with factory() as s:
        [run] = s.scalars(select(Run).where(Run.search_id == sid)).all()
        assert run.status == RunStatus.RUNNING
        failed = s.get_one(FinalModel, second.target_id).candidate_id
    run_final(factory, third)
    with factory() as s:
        run = s.get_one(Run, run.id)
        assert run.status == RunStatus.FAILED
        assert run.error == f"final training: of candidate {failed}: out of memory"
        assert s.get_one(Search, sid).status == SearchStatus.FAILED
        assert [f.status for f in s.scalars(select(FinalModel).order_by(FinalModel.id))] == [
            FinalStatus.SUCCEEDED, FinalStatus.FAILED, FinalStatus.SUCCEEDED]


def test_cancel_withdraws_every_queued_final_training(store: Store) -> None:
    sid = make_search(store, **PARETO_SEARCH)
    finals = _children(store, sid)
    factory = store.session_factory
    assert in_transaction(factory, lambda s: planner.claim(s, finals[0], "w")) is not None
    withdrawn = in_transaction(factory, lambda s: planner.cancel_search(s, sid))
    assert sorted(withdrawn) == sorted(j.job_id for j in finals[1:])
    with factory() as s:
        statuses = [f.status for f in s.scalars(select(FinalModel).order_by(FinalModel.id))]
    assert statuses == [FinalStatus.RUNNING, FinalStatus.CANCELLED, FinalStatus.CANCELLED]


def test_a_dead_workers_final_training_is_retried_under_its_own_final_models_id(store: Store) -> None:
    sid = make_search(store, **PARETO_SEARCH)
    finals = _children(store, sid)
    factory = store.session_factory
    lost = finals[1]
    assert in_transaction(factory, lambda s: planner.claim(s, lost, "doomed")) is not None
    with factory.begin() as s:
        s.get_one(FinalModel, lost.target_id).heartbeat_at = utcnow() - timedelta(hours=1)
    [stale] = in_transaction(factory, lambda s: planner.stale_jobs(s, utcnow() - timedelta(minutes=5)))
    assert stale.job == lost and stale.search_id == sid
    [retry] = in_transaction(factory, lambda s: planner.retry_stale(s, stale))
    assert retry == Job(JobKind.FINAL, lost.target_id, f"affnas-final-{lost.target_id}-a1")
    assert in_transaction(factory, lambda s: planner.claim(s, lost, "late")) is None  # the lost attempt's job
    waiting = in_transaction(factory, lambda s: planner.waiting_jobs(s, utcnow() + timedelta(seconds=1)))
    assert sorted(j.job_id for j in waiting if j.kind is JobKind.FINAL) == sorted(
        [finals[0].job_id, retry.job_id, finals[2].job_id])
    for job in (finals[0], retry, finals[2]):
        run_final(factory, job)
    with factory() as s:
        assert s.get_one(Search, sid).status == SearchStatus.SUCCEEDED


def test_a_threshold_search_still_trains_one_final_model_per_run_on_its_best(store: Store) -> None:
    sid = make_search(store, flops_multipliers=[0.25, 1.0], generations=3, children=4, constraints=["latency"])
    finals = _children(store, sid)
    with store.session_factory() as s:
        runs = s.scalars(select(Run).where(Run.search_id == sid).order_by(Run.id)).all()
        rows = s.scalars(select(FinalModel).order_by(FinalModel.id)).all()
        assert s.get_one(Search, sid).strategy == "evolution"
    assert [(r.run_id, r.candidate_id) for r in rows] == [(run.id, run.best_candidate_id) for run in runs]
    assert [(j.target_id, j.job_id) for j in finals] == [(r.id, f"affnas-final-{r.id}-a0") for r in rows]
