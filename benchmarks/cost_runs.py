"""The cost benchmark's runs, from the store or from the TPE baseline, as :mod:`benchmarks.cost_measures` reads them.

:func:`store_steps` turns a run's candidates (every one, rejected and unpicked proposals included, in generation and
slot order) into :class:`~benchmarks.cost_measures.Step` s; :func:`run_entry` measures a run's steps and retrains
the networks it held at its checkpoints (:func:`benchmarks.bench_strategies.retrain_and_score`: from scratch, one
recipe, scored on the test split), each distinct network once.
"""

from __future__ import annotations

import bisect
from pathlib import Path
from typing import Any

from benchmarks.cost_measures import (
    CACHED,
    REJECTED,
    TRAINED,
    Step,
    budget,
    checkpoints,
    curve,
    predictor_tau,
    proxy_rho,
)


def _source(session: Any, row: Any) -> str:
    """Where a cached candidate's result came from: its own run, its search's other run, or another search."""
    from core.db.models import Candidate

    source = session.get(Candidate, row.cached_from_id) if row.cached_from_id is not None else None
    if source is None or source.search_id != row.search_id:
        return "prior"
    return "run" if source.run_id == row.run_id else "search"


def store_steps(session: Any, run_id: int) -> tuple[list[Step], dict[str, Any], int]:
    """The run's candidates as steps (:mod:`benchmarks.cost_measures`), in search order; the genome of each by its
    canonical form; and how many were pruned.

    What the predictor had seen comes from its generation's record (:attr:`core.db.models.Generation.predictor`:
    ``fitted_on``, the points it was fitted on, and ``seen_slots``, the children whose network was among them);
    without one, the team's trained candidates finished before the child was proposed."""
    from sqlalchemy import select

    from core.db.models import Candidate, Generation
    from core.states import CandidateStatus
    from search_space.genome import Genome

    rows = list(session.scalars(select(Candidate).where(Candidate.run_id == run_id)).all())
    rows.sort(key=lambda c: (c.generation, -1 if c.slot is None else c.slot, c.id))
    finished = sorted(t for t in session.scalars(select(Candidate.finished_at).where(
        Candidate.status == CandidateStatus.SUCCEEDED, Candidate.fully_trained.is_(True),
        Candidate.finished_at.is_not(None))).all())
    records = {g.index: g.predictor for g in session.scalars(select(Generation).where(Generation.run_id == run_id))
               if g.predictor}
    steps = []
    for c in rows:
        if c.status == CandidateStatus.CACHED:
            kind, source = CACHED, _source(session, c)
        else:
            kind, source = (TRAINED if c.images_trained else REJECTED), "run"
        whole = c.status in (CandidateStatus.SUCCEEDED, CandidateStatus.CACHED) and c.fully_trained \
            and c.prune_reason is None and c.penalty is not None
        proxies = {k: float(v) for k, v in (c.proxies or {}).items() if isinstance(v, (int, float))}
        record = records.get(c.generation) or {}
        fitted_on = record.get("fitted_on")
        steps.append(Step(c.canonical, kind, images=int(c.images_trained or 0), source=source,
                          penalty=c.penalty if whole else None, val_mean=c.val_acc_mean if whole else None,
                          predicted=c.predicted_accuracy, seen=c.slot in (record.get("seen_slots") or ()),
                          seen_before=int(fitted_on) if isinstance(fitted_on, int)
                          else bisect.bisect_left(finished, c.created_at), proxies=proxies))
    genomes = {c.canonical: Genome.from_dict(c.genome) for c in rows}
    return steps, genomes, sum(c.prune_reason is not None for c in rows)


def counts(steps: list[Step], pruned: int = 0) -> dict[str, int]:
    """How many children were trained, took their result from elsewhere (the dedup), were not trained (rejected or
    not picked), were pruned and were predicted."""
    return {"trained": sum(s.kind == TRAINED for s in steps), "taken": sum(s.kind == CACHED for s in steps),
            "not_trained": sum(s.kind == REJECTED for s in steps), "pruned": pruned,
            "predicted": sum(s.predicted is not None for s in steps)}


def run_entry(steps: list[Step], planned: int, shares: list[float], genomes: dict[str, Any], retrain: Any,
              spec: Any, cache: Path, retrained: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A run's figures: budget, best-so-far curve, checkpoints with their held networks retrained, the final one's
    retrained scores, the predictor's τ and the proxies' ρ. ``genomes``: canonical → genome of every trained child;
    ``retrained``: canonical → retrained scores, filled as networks are retrained (shared by a search's runs)."""
    from benchmarks.bench_strategies import retrain_and_score
    from search_space.cost import genome_flops

    points = checkpoints(steps, planned, shares)
    for point in points:
        canonical = point["canonical"]
        if canonical is None:
            point["test_mean"] = None
            continue
        if canonical not in retrained:
            retrained[canonical] = retrain_and_score(genomes[canonical], spec, retrain, cache)
        point["test_mean"] = retrained[canonical]["test_accuracy"]["mean"]
    final = points[-1]["canonical"]
    by_step = curve(steps)
    best_penalty = [[spent, steps[best].penalty if best is not None else None] for spent, best in by_step]
    entry: dict[str, Any] = {"budget": budget(steps), "planned": planned, "curve": best_penalty,
                             "checkpoints": points, "predictor": predictor_tau(steps), "proxies": proxy_rho(steps)}
    if final is not None:
        entry |= {"best": final, "best_mflops": genome_flops(genomes[final]) / 1e6, "retrained": retrained[final]}
    return entry
