"""A team's searches and results a predictor can learn: for the predictor's tests (core and worker).

:func:`learnable_accuracy` is a smooth function of a network's Flops and head (what a
regressor on :mod:`search_space.features` can recover), unlike
:func:`tests.support.planning.hashed_result`, which no feature predicts.
"""

from __future__ import annotations

import math
import random
from typing import Any

from sqlalchemy.orm import Session

from core.datasets.catalog import BUILTIN
from core.db.models import Candidate
from core.orchestrator import create_search
from core.results import EvaluationResult
from search_space.cost import genome_flops
from search_space.devices import STM32F746G_DISCO
from search_space.genome import Genome
from server.schemas.searches import SearchRequest
from server.store import Store
from server.submission import new_search
from tests.support.planning import SMALL_SEARCH


def new_team(store: Store) -> int:
    team, _ = store.create_team(f"predictor-{random.randrange(1 << 30)}")
    return team.id


def team_search(store: Store, team_id: int, **changes: Any) -> int:
    """A search of team ``team_id`` of :data:`SMALL_SEARCH` with ``changes``, recorded (``queued``)."""
    request = SearchRequest(**{**SMALL_SEARCH, **changes})
    return create_search(store.session_factory, new_search(team_id, request, BUILTIN["synthetic"], STM32F746G_DISCO,
                                                           request.resolved_space()))


def learnable_accuracy(genome: Genome) -> float:
    """More Flops and a wider head reach more, smoothly: in [0.1, 0.9]."""
    value = 0.2 + 0.15 * (math.log10(max(genome_flops(genome), 1)) - 5.0) + 0.004 * genome.head_filters
    return min(0.9, max(0.1, value))


def learnable_result(session: Session, candidate_id: int) -> EvaluationResult:
    """A child's result whose mean accuracy is :func:`learnable_accuracy` of its genome."""
    acc = learnable_accuracy(Genome.from_dict(session.get_one(Candidate, candidate_id).genome))
    return EvaluationResult(val_accuracy={"background": acc, "grasp": acc, "dont_grasp": acc, "mean": acc},
                            val_miou=acc, val_loss=1 - acc, penalty=1 - acc, epochs_run=1, train_seconds=0.5)
