"""The regressor: trained networks' features → their mean validation accuracy (scikit-learn, torch-free).

:func:`fit_predictor` fits :data:`MODEL` on distinct networks and their ``val_acc_mean``, or
says why it cannot: fewer than :data:`MIN_TRAINING_POINTS` distinct networks, targets that do
not vary, or any error of the fit. It never raises: the planner falls back to the strategy's
own proposals with the reason (:class:`Unfit`).

The model is the mean of two regressors on :mod:`search_space.features`: a random forest,
robust on the 10–500 points a team's history holds (no scaling, no tuning, any interaction
of the features), and a ridge regression on the standardised features (its penalty chosen
by leave-one-out), which carries a trend beyond the networks seen, where every tree of a
forest answers the same (an evolution that starts from the minimal network proposes networks
smaller than any a team trained before). A prediction is clipped to [0, 1]. It is
deterministic: a fixed ``random_state``, the points sorted by canonical genome, one thread. A
network trained several times (other seeds, other searches) is one point, the mean of its
accuracies.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from search_space.features import genome_features
from search_space.genome import Genome

MODEL = "forest+ridge"
"""The name the generations' records give the regressor."""
MIN_TRAINING_POINTS = 8
"""Fewer distinct trained networks than this and the predictor does not fit (a forest of fewer ranks by noise)."""
N_ESTIMATORS = 64
MIN_SAMPLES_LEAF = 2
MAX_FEATURES = 0.5
"""The share of the features each split of a tree considers (decorrelates the trees, halves the fit)."""
RANDOM_STATE = 0
RIDGE_ALPHAS = (0.01, 0.1, 1.0, 10.0, 100.0)
"""The ridge penalties leave-one-out chooses from."""
CONSTANT_SPREAD = 1e-9
"""Targets whose range is below this do not vary: there is nothing to rank by."""


@dataclass(frozen=True, slots=True)
class TrainingPoint:
    """One trained network: its canonical genome and the mean validation accuracy it reached."""

    canonical: str
    val_acc_mean: float


@dataclass(frozen=True, slots=True)
class Unfit:
    """Why the predictor could not fit, and on how many distinct trained networks it tried."""

    reason: str
    fitted_on: int


@dataclass(frozen=True, slots=True)
class Fitted:
    """A fitted regressor and the distinct networks it was fitted on."""

    regressor: Any
    fitted_on: int
    seen: frozenset[str]
    """The canonical strings of the networks it was fitted on (a prediction of one of them is not a forecast)."""
    model: str = MODEL

    def predict(self, genomes: Sequence[Genome]) -> list[float]:
        """The expected mean validation accuracy of each genome, in [0, 1]."""
        if not genomes:
            return []
        predicted = self.regressor.predict([list(genome_features(g)) for g in genomes])
        return [min(1.0, max(0.0, float(value))) for value in predicted]


def deduplicated(points: Sequence[TrainingPoint]) -> list[TrainingPoint]:
    """One point per network (the mean of its finite accuracies), sorted by canonical genome."""
    scores: dict[str, list[float]] = {}
    for point in points:
        if math.isfinite(point.val_acc_mean):
            scores.setdefault(point.canonical, []).append(point.val_acc_mean)
    return [TrainingPoint(canonical, sum(values) / len(values)) for canonical, values in sorted(scores.items())]


def fit_predictor(points: Sequence[TrainingPoint], what: str = "trained networks") -> Fitted | Unfit:
    """Fit on ``points`` (deduplicated here); :class:`Unfit` with the reason when it cannot.

    ``what`` names the points in a reason (``distinct trained networks of this team on this dataset and recipe``).
    """
    distinct = deduplicated(points)
    n = len(distinct)
    if n < MIN_TRAINING_POINTS:
        return Unfit(f"{n} {what}, at least {MIN_TRAINING_POINTS} needed", n)
    targets = [p.val_acc_mean for p in distinct]
    if max(targets) - min(targets) < CONSTANT_SPREAD:
        return Unfit(f"the {n} {what} all reached val_acc_mean {targets[0]:.4g}: nothing to rank by", n)
    try:
        features = [list(genome_features(Genome.from_canonical(p.canonical))) for p in distinct]
        regressor = _regressor()
        regressor.fit(features, targets)
    except Exception as exc:
        return Unfit(f"the fit on {n} {what} failed: {type(exc).__name__}: {exc}", n)
    return Fitted(regressor=regressor, fitted_on=n, seen=frozenset(p.canonical for p in distinct))


def _regressor() -> Any:
    """:data:`MODEL`, unfitted: the mean of a random forest and a ridge regression on standardised features."""
    from sklearn.ensemble import RandomForestRegressor, VotingRegressor
    from sklearn.linear_model import RidgeCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    forest = RandomForestRegressor(n_estimators=N_ESTIMATORS, min_samples_leaf=MIN_SAMPLES_LEAF,
                                   max_features=MAX_FEATURES, random_state=RANDOM_STATE, n_jobs=1)
    ridge = make_pipeline(StandardScaler(), RidgeCV(alphas=RIDGE_ALPHAS))
    return VotingRegressor([("forest", forest), ("ridge", ridge)], n_jobs=1)
