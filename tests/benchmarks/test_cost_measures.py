"""The cost benchmark's measures: the budget of every image × epoch trained, the held network, the reach rule and the
rank correlations, on hand-made runs."""

from __future__ import annotations

import pytest

from benchmarks.cost_measures import (
    CACHED,
    REJECTED,
    TRAINED,
    Step,
    budget,
    checkpoints,
    curve,
    held_at,
    predictor_tau,
    proxy_rho,
    reach,
)


def _run() -> list[Step]:
    return [
        Step("a", TRAINED, images=100, penalty=0.6, val_mean=0.4),
        Step("r", REJECTED),  # over a constraint: never trained, costs nothing
        Step("b", TRAINED, images=40),  # pruned after 2 of 5 epochs: its 2 epochs count, it is never a best
        Step("a", CACHED, images=100, source="run", penalty=0.6, val_mean=0.4),  # repeated within the run: free
        Step("c", CACHED, images=100, source="search", penalty=0.5, val_mean=0.5),  # the other run trained it
        Step("d", CACHED, images=100, source="prior", penalty=0.55, val_mean=0.45),  # the team's earlier search
        Step("e", TRAINED, images=100, penalty=0.4, val_mean=0.6),  # e.g. inherited weights: its own epochs only
    ]


def test_the_budget_counts_every_trained_image_epoch_and_what_the_other_run_trained_but_not_the_earlier_search():
    assert budget(_run()) == {"spent": 240, "reused": 100, "total": 340, "prior": 100}


def test_the_curve_gives_the_budget_so_far_and_the_best_fully_trained_child_so_far():
    assert curve(_run()) == [(100, 0), (100, 0), (140, 0), (140, 0), (240, 4), (240, 4), (340, 6)]


def test_the_network_held_at_a_budget_is_the_best_of_what_was_trained_within_it():
    steps = _run()
    assert held_at(steps, 99) == (0, None)
    assert held_at(steps, 239) == (140, 0)
    assert held_at(steps, 240) == (240, 4)
    assert held_at(steps, 10_000) == (340, 6)


def test_checkpoints_are_shares_of_the_planned_budget_then_the_runs_end():
    points = checkpoints(_run(), planned=400, shares=[0.5, 0.25])
    assert points == [{"share": 0.25, "budget": 100, "canonical": "a"},
                      {"share": 0.5, "budget": 140, "canonical": "a"},
                      {"share": None, "budget": 340, "canonical": "e"}]
    assert checkpoints([], planned=400, shares=[0.25]) == [
        {"share": 0.25, "budget": 0, "canonical": None}, {"share": None, "budget": 0, "canonical": None}]


def test_a_run_reaches_the_default_at_its_first_checkpoint_whose_held_network_retrains_to_the_target():
    points = [{"budget": 340, "test_mean": 0.52}, {"budget": 100, "test_mean": 0.45},
              {"budget": 140, "test_mean": 0.50}, {"budget": 0, "test_mean": None}]
    assert reach(points, 0.50)["budget"] == 140
    assert reach(points, 0.44)["budget"] == 100
    assert reach(points, 0.53) is None
    assert reach(points, None) is None


def test_the_predictors_tau_is_over_trained_children_it_had_not_seen_and_after_50_over_the_later_ones():
    steps = [Step(str(i), TRAINED, images=1, val_mean=v, predicted=p, seen_before=seen)
             for i, (p, v, seen) in enumerate([(0.1, 0.2, 10), (0.2, 0.3, 10), (0.3, 0.1, 10),
                                               (0.4, 0.4, 60), (0.5, 0.5, 60), (0.6, 0.6, 60)])]
    steps += [Step("seen", TRAINED, images=1, val_mean=0.0, predicted=0.9, seen=True, seen_before=60),
              Step("pruned", TRAINED, images=1, predicted=0.95, seen_before=60),
              Step("taken", CACHED, val_mean=0.0, predicted=0.99, seen_before=60)]
    tau = predictor_tau(steps)
    assert tau["n"] == 6 and tau["tau"] == pytest.approx(11 / 15)  # 13 concordant pairs, 2 discordant
    assert tau["n_after_50"] == 3 and tau["tau_after_50"] == pytest.approx(1.0)
    constant = [Step(str(i), TRAINED, val_mean=0.5, predicted=float(i)) for i in range(4)]
    assert predictor_tau(constant)["tau"] is None
    assert predictor_tau(steps[:2])["tau"] is None  # fewer than 3


def test_each_proxys_spearman_rho_is_over_the_trained_children_that_have_it():
    steps = [Step(str(i), TRAINED, val_mean=v, proxies={"synflow": s, "naswot": -s} if i < 3 else {"synflow": s})
             for i, (s, v) in enumerate([(1.0, 0.1), (2.0, 0.2), (3.0, 0.3), (4.0, 0.35)])]
    steps.append(Step("x", REJECTED, proxies={"synflow": 0.0}))
    rho = proxy_rho(steps)
    assert rho["synflow"] == {"rho": pytest.approx(1.0), "n": 4}
    assert rho["naswot"] == {"rho": pytest.approx(-1.0), "n": 3}
