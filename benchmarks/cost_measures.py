"""What the cost benchmark (:mod:`benchmarks.bench_cost`) measures of a run, as pure functions of its children.

A run's children are :class:`Step` s in search order (generation, then slot; a peer baseline's trials in the order
it asked for them), whatever proposed them:

- **The budget** (:func:`budget`) is every image × epoch the run's children trained: a trained child's
  ``images_trained`` (training crops × the epochs it trained: under successive halving all its rungs, a pruned child
  the epochs it ran before it stopped, a child that inherited its parent's weights only its own epochs, the parent's
  being counted once, as the parent's own) is ``spent``; a child whose result was taken from the search's other run
  (the planner's dedup) is ``reused`` at the cost of the training it took; ``total`` is their sum, what the run alone
  would have spent. A child whose result came from another search of the team (a warm-started search after its
  earlier one) is ``prior``: paid for by that search, not counted in ``total``. A child repeated within the run, a
  rejected proposal and one the predictor did not pick cost nothing. Final trainings and the benchmark's retraining
  are never counted.
- **The network held at a budget** (:func:`held_at`): the best child (lowest penalty, fully trained, not pruned) of
  those trained by the time the run had spent that much, as the search would deliver it if stopped there.
- **Reaching the default** (:func:`reach`): the run's held network is retrained from scratch at a few checkpoints
  (shares of the default configuration's planned budget, then the run's end); the run *reaches* the default's
  quality at the first checkpoint whose held network's retrained test mean accuracy is at least the default's final
  one (same seed and threshold). Retraining every prefix-best would be exact and several times dearer; the
  checkpoints give the budget to their resolution, and a reach is never earlier than the budget reported.
- **The predictor's rank correlation** (:func:`predictor_tau`): Kendall's τ between what the predictor said of a
  child before it trained and the validation mean accuracy it then trained to, over the children it ranked that the
  run trained fully and whose network it had not been fitted on; also over those ranked by a predictor fitted on at
  least :data:`TAU_AFTER` trained candidates.
- **The proxies' rank correlation** (:func:`proxy_rho`): Spearman's ρ between each zero-cost proxy and the validation
  mean accuracy, over the fully trained children that have it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

TRAINED, CACHED, REJECTED = "trained", "taken", "untrained"
"""A step's kind: trained by the run (its cost spent), its result taken from elsewhere, or not trained."""
TAU_AFTER = 50
"""The issue's goal reads the predictor's τ after this many trained candidates."""


@dataclass(frozen=True, slots=True)
class Step:
    """One child of a run, in search order, as the budget and the measures see it."""

    canonical: str
    kind: str
    """:data:`TRAINED`, :data:`CACHED` (its result taken from an identical child) or :data:`REJECTED` (not trained)."""
    images: int = 0
    """Images × epochs: its training (trained), or the training it took its result from (cached)."""
    source: str = "run"
    """Where a cached result came from: ``run`` (earlier in this run), ``search`` (the search's other run) or
    ``prior`` (another search of the team)."""
    penalty: float | None = None
    """Its penalty when it may be the run's best (fully trained, not pruned); ``None`` otherwise."""
    val_mean: float | None = None
    """Its validation mean accuracy when fully trained and not pruned."""
    predicted: float | None = None
    """What the predictor said of it before it trained (``None``: no predictor ranked it)."""
    seen: bool = False
    """Whether its network was among those the predictor was fitted on (then its prediction is not on unseen data)."""
    seen_before: int = 0
    """The trained candidates the predictor was fitted on when it ranked this child."""
    proxies: dict[str, float] = field(default_factory=dict)


def budget(steps: Sequence[Step]) -> dict[str, int]:
    """``spent``, ``reused``, ``total`` (their sum) and ``prior`` (the module's docstring), images × epochs."""
    spent = sum(s.images for s in steps if s.kind == TRAINED)
    reused = sum(s.images for s in steps if s.kind == CACHED and s.source == "search")
    prior = sum(s.images for s in steps if s.kind == CACHED and s.source == "prior")
    return {"spent": spent, "reused": reused, "total": spent + reused, "prior": prior}


def cost(step: Step) -> int:
    """What ``step`` adds to its run's ``total``."""
    if step.kind == TRAINED or (step.kind == CACHED and step.source == "search"):
        return step.images
    return 0


def curve(steps: Sequence[Step]) -> list[tuple[int, int | None]]:
    """After each step: the run's budget so far and the index of its best step so far (``None``: none yet)."""
    out: list[tuple[int, int | None]] = []
    spent, best = 0, None
    for i, s in enumerate(steps):
        spent += cost(s)
        if s.penalty is not None and (best is None or s.penalty < (steps[best].penalty or math.inf)):
            best = i
        out.append((spent, best))
    return out


def held_at(steps: Sequence[Step], at: float) -> tuple[int, int | None]:
    """(budget actually spent, index of the best step) once the run has spent all it could within ``at``: every
    step whose running budget is at most ``at``, in order, stopping at the first that goes over."""
    spent, best = 0, None
    for total, index in curve(steps):
        if total > at:
            break
        spent, best = total, index
    return spent, best


def checkpoints(steps: Sequence[Step], planned: int, shares: Sequence[float]) -> list[dict[str, Any]]:
    """The held network at each share of ``planned`` (the default configuration's planned budget), then at the run's
    end (``share`` ``None``): ``budget`` (spent by then) and ``canonical`` (``None``: no best yet)."""
    out = []
    for share in sorted(shares):
        spent, best = held_at(steps, share * planned)
        out.append({"share": share, "budget": spent, "canonical": steps[best].canonical if best is not None else None})
    final = curve(steps)
    spent, best = final[-1] if final else (0, None)
    out.append({"share": None, "budget": spent, "canonical": steps[best].canonical if best is not None else None})
    return out


def reach(points: Sequence[dict[str, Any]], target: float | None) -> dict[str, Any] | None:
    """The first checkpoint (in budget order) whose held network retrained to a test mean of at least ``target``;
    ``None`` when none did (or there is no target). A checkpoint's ``test_mean`` is its retrained figure."""
    if target is None:
        return None
    for point in sorted(points, key=lambda p: p["budget"]):
        if point.get("test_mean") is not None and point["test_mean"] >= target - 1e-12:
            return point
    return None


def _ranked(pairs: Sequence[tuple[float, float]], method: str) -> float | None:
    """Kendall's τ (``kendall``) or Spearman's ρ of ``pairs``; ``None`` for fewer than 3 or a constant side."""
    if len(pairs) < 3 or len({a for a, _ in pairs}) < 2 or len({b for _, b in pairs}) < 2:
        return None
    from scipy import stats

    xs, ys = [a for a, _ in pairs], [b for _, b in pairs]
    value = stats.kendalltau(xs, ys).statistic if method == "kendall" else stats.spearmanr(xs, ys).statistic
    return None if value is None or math.isnan(float(value)) else float(value)


def predictor_tau(steps: Sequence[Step], after: int = TAU_AFTER) -> dict[str, Any]:
    """Kendall's τ of the predictor's figure against the trained validation mean, over every child it ranked that
    trained fully (``tau``, ``n``) and over those proposed once the team had ``after`` trained candidates."""
    pairs = [(s.predicted, s.val_mean, s.seen_before) for s in steps if s.kind == TRAINED and not s.seen
             and s.predicted is not None and s.val_mean is not None]
    late = [(p, v) for p, v, seen in pairs if seen >= after]
    return {"tau": _ranked([(p, v) for p, v, _ in pairs], "kendall"), "n": len(pairs),
            f"tau_after_{after}": _ranked(late, "kendall"), f"n_after_{after}": len(late)}


def proxy_rho(steps: Sequence[Step]) -> dict[str, dict[str, Any]]:
    """Per proxy name, Spearman's ρ of its score against the trained validation mean, and how many children."""
    names = sorted({name for s in steps for name in s.proxies})
    out = {}
    for name in names:
        pairs = [(float(s.proxies[name]), s.val_mean) for s in steps if s.kind == TRAINED and s.val_mean is not None
                 and isinstance(s.proxies.get(name), (int, float))]
        out[name] = {"rho": _ranked(pairs, "spearman"), "n": len(pairs)}
    return out
