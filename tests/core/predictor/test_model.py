"""The predictor's regressor (core.predictor.model): why it does not fit, and how it ranks networks it never saw."""

from __future__ import annotations

import random

from scipy.stats import kendalltau

from core.predictor import MIN_TRAINING_POINTS, Fitted, TrainingPoint, Unfit, fit_predictor
from core.predictor.model import deduplicated
from search_space.genome import Genome
from search_space.space import SearchSpace, random_genome
from tests.support.predicting import learnable_accuracy


def genomes(n: int, seed: int) -> list[Genome]:
    rng = random.Random(seed)
    drawn: dict[str, Genome] = {}
    while len(drawn) < n:
        genome = random_genome(rng, SearchSpace())
        drawn[genome.canonical()] = genome
    return list(drawn.values())


def points(of: list[Genome]) -> list[TrainingPoint]:
    return [TrainingPoint(g.canonical(), learnable_accuracy(g)) for g in of]


def test_too_few_distinct_networks_do_not_fit_and_say_how_many() -> None:
    few = points(genomes(MIN_TRAINING_POINTS - 1, 1))
    unfit = fit_predictor(few + few, "networks of this team")  # each trained twice: still 7 networks
    assert unfit == Unfit(f"{MIN_TRAINING_POINTS - 1} networks of this team, at least {MIN_TRAINING_POINTS} needed",
                          MIN_TRAINING_POINTS - 1)
    assert fit_predictor([], "networks") == Unfit(f"0 networks, at least {MIN_TRAINING_POINTS} needed", 0)
    assert isinstance(fit_predictor(points(genomes(MIN_TRAINING_POINTS, 1))), Fitted)


def test_constant_targets_do_not_fit() -> None:
    same = [TrainingPoint(g.canonical(), 0.5) for g in genomes(12, 2)]
    unfit = fit_predictor(same, "networks")
    assert isinstance(unfit, Unfit) and unfit.fitted_on == 12
    assert unfit.reason == "the 12 networks all reached val_acc_mean 0.5: nothing to rank by"


def test_a_fit_that_fails_is_a_reason_not_an_exception() -> None:
    broken = [*points(genomes(10, 3)), TrainingPoint("not a genome", 0.4)]
    unfit = fit_predictor(broken, "networks")
    assert isinstance(unfit, Unfit) and unfit.fitted_on == 11
    assert unfit.reason.startswith("the fit on 11 networks failed: GenomeError: canonical")


def test_duplicates_are_one_point_at_their_mean_and_nan_is_left_out() -> None:
    assert deduplicated([TrainingPoint("b", 0.25), TrainingPoint("a", 0.5), TrainingPoint("b", 0.75),
                         TrainingPoint("a", float("nan"))]) == [TrainingPoint("a", 0.5), TrainingPoint("b", 0.5)]


def test_it_ranks_networks_it_never_saw_and_is_deterministic() -> None:
    seen, unseen = genomes(60, 4), genomes(40, 5)
    unseen = [g for g in unseen if g.canonical() not in {s.canonical() for s in seen}]
    fitted = fit_predictor(points(seen))
    again = fit_predictor(list(reversed(points(seen))))
    assert isinstance(fitted, Fitted) and isinstance(again, Fitted)
    assert fitted.fitted_on == 60 and fitted.seen == {g.canonical() for g in seen}
    predicted = fitted.predict(unseen)
    assert predicted == again.predict(unseen)  # the order of the points does not matter, nor does the run
    assert all(0.0 <= p <= 1.0 for p in predicted)
    tau = kendalltau(predicted, [learnable_accuracy(g) for g in unseen]).statistic
    assert tau > 0.6, tau
    assert fitted.predict([]) == []
