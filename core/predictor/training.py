"""What the predictor of a search is fitted on: its team's trained candidates on its dataset and recipe.

The *scope* of a search (:class:`Scope`) is its team, its dataset and the part of its
child-training recipe that changes what a network reaches (:data:`RECIPE_FIELDS`: ``epochs``,
``batch_size``, ``lr``, ``patience``, ``val_fraction``), with its ``inherit`` flag (a child
that starts from its parent's weights scores differently from one trained afresh). The
recipe's ``seed`` does not enter (another seed is another draw of the same result, and
deduplication averages them), nor its ``penalty`` (what selection minimises, not how a
child trains), nor ``final_epochs``. Never another team's candidates.

The points are the scope's ranked (succeeded or cached), fully trained candidates with a
``val_acc_mean``: a child stopped at a lower rung or pruned is not fully trained and does
not count. :func:`predictor_for` refits as results arrive and keeps one fit per scope in the
process (:data:`CACHE_SIZE` of them), reused while the scope's points are the same ones
(their count, largest and summed ids), so the generations of a search do not refit for nothing.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from sqlalchemy import ColumnElement, func, select
from sqlalchemy.orm import Session

from core.db.models import Candidate, Search
from core.predictor.model import Fitted, TrainingPoint, Unfit, fit_predictor
from core.recipe import Recipe
from core.simulated import reusable_by
from core.states import RANKED

RECIPE_FIELDS: tuple[str, ...] = ("epochs", "batch_size", "lr", "patience", "val_fraction")
"""The child-training recipe's fields two searches must share for one's candidates to inform the other's predictor."""
WHAT = "distinct trained networks of this team on this dataset and recipe"
"""How a reason names the points."""
CACHE_SIZE = 32
"""Fits kept per process, the least recently used dropped first."""


@dataclass(frozen=True, slots=True)
class Scope:
    """The candidates a search's predictor may learn from: one team, one dataset, one recipe and ``inherit``."""

    team_id: int
    dataset_id: int
    inherit: bool
    recipe: tuple[tuple[str, Any], ...]
    """The values of :data:`RECIPE_FIELDS`, in that order."""


def scope_of(search: Search) -> Scope:
    """``search``'s scope (its recorded recipe, the defaults of fields it predates filled in)."""
    recipe = Recipe.model_validate(search.recipe).child_training()
    return Scope(search.team_id, search.dataset_id, bool(search.inherit),
                 tuple((name, recipe[name]) for name in RECIPE_FIELDS))


def scope_searches(session: Session, scope: Scope) -> list[int]:
    """The ids of the searches in ``scope``: the team's on the dataset, with the same ``inherit`` and recipe fields."""
    rows = session.execute(select(Search).where(
        Search.team_id == scope.team_id, Search.dataset_id == scope.dataset_id, Search.inherit.is_(scope.inherit))
        .order_by(Search.id)).scalars().all()
    return [row.id for row in rows if scope_of(row).recipe == scope.recipe]


Reusable = tuple[ColumnElement[bool], ...]
"""Further conditions on the points (:func:`core.simulated.reusable_by`: a real search's predictor takes no
simulated result)."""


def _points_of(search_ids: list[int], reusable: Reusable) -> Any:
    return (Candidate.search_id.in_(search_ids), Candidate.status.in_(RANKED), Candidate.fully_trained.is_(True),
            Candidate.val_acc_mean.is_not(None), *reusable)


def training_points(session: Session, search_ids: list[int], reusable: Reusable = ()) -> list[TrainingPoint]:
    """Every ranked, fully trained candidate of these searches (that meets ``reusable``) as a point (duplicates
    included, oldest first)."""
    if not search_ids:
        return []
    rows = session.execute(select(Candidate.canonical, Candidate.val_acc_mean)
                           .where(*_points_of(search_ids, reusable)).order_by(Candidate.id)).all()
    return [TrainingPoint(canonical, float(value)) for canonical, value in rows if value is not None]


def _signature(session: Session, search_ids: list[int], reusable: Reusable) -> tuple[int, int, int]:
    if not search_ids:
        return (0, 0, 0)
    count, largest, total = session.execute(
        select(func.count(), func.max(Candidate.id), func.sum(Candidate.id))
        .where(*_points_of(search_ids, reusable))).one()
    return (int(count or 0), int(largest or 0), int(total or 0))


_CACHE: OrderedDict[tuple[str, Scope], tuple[tuple[int, int, int], Fitted | Unfit]] = OrderedDict()
_LOCK = threading.Lock()


def predictor_for(session: Session, search: Search) -> Fitted | Unfit:
    """The predictor of ``search``'s scope on the points recorded so far (refitted when they changed)."""
    scope = scope_of(search)
    ids = scope_searches(session, scope)
    reusable = reusable_by(search)
    signature = _signature(session, ids, reusable)
    key = (session.get_bind().engine.url.render_as_string(hide_password=True), scope)
    with _LOCK:
        cached = _CACHE.get(key)
        if cached is not None and cached[0] == signature:
            _CACHE.move_to_end(key)
            return cached[1]
    fitted = fit_predictor(training_points(session, ids, reusable), WHAT)
    with _LOCK:
        _CACHE[key] = (signature, fitted)
        _CACHE.move_to_end(key)
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return fitted


def clear_cache() -> None:
    """Forget every fit of this process (tests)."""
    with _LOCK:
        _CACHE.clear()
