"""The performance predictor: a team's trained candidates teach it which proposed networks will do well.

- :mod:`core.predictor.model`: the regressor (scikit-learn) on :mod:`search_space.features`, or why it cannot fit;
- :mod:`core.predictor.training`: what it is fitted on (the team's candidates on the same dataset and recipe) and
  the per-process cache of fits;
- :mod:`core.predictor.record`: what a generation records of it;
- :mod:`core.predictor.correlation`: its rank correlation, read from the store.

The planner uses it in :mod:`core.planner.predicted`.
"""

from core.predictor.correlation import RankCorrelation, predicted_and_reached, predictor_rank_correlation
from core.predictor.model import MIN_TRAINING_POINTS, MODEL, Fitted, TrainingPoint, Unfit, fit_predictor
from core.predictor.record import BY_ACCURACY, BY_FRONT, describe, fallback_record, ranked_record
from core.predictor.training import RECIPE_FIELDS, Scope, clear_cache, predictor_for, scope_of, scope_searches

__all__ = [
    "BY_ACCURACY",
    "BY_FRONT",
    "MIN_TRAINING_POINTS",
    "MODEL",
    "RECIPE_FIELDS",
    "Fitted",
    "RankCorrelation",
    "Scope",
    "TrainingPoint",
    "Unfit",
    "clear_cache",
    "describe",
    "fallback_record",
    "fit_predictor",
    "predicted_and_reached",
    "predictor_for",
    "predictor_rank_correlation",
    "ranked_record",
    "scope_of",
    "scope_searches",
]
