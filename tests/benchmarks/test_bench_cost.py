"""The cost benchmark's plan: every configuration is a valid request (or the peer baseline), warm starts follow an
earlier search; and, slowly, one tiny search of each kind end to end."""

from __future__ import annotations

import json

import pytest

from benchmarks import bench_cost as bench


def test_every_configuration_is_a_search_request_the_service_accepts_or_the_peer_baseline():
    args = {"multipliers": list(bench.MULTIPLIERS), "generations": 2, "children": 2, "epochs": 1}
    assert bench.DEFAULT in bench.CONFIGS and bench.CONFIGS[bench.DEFAULT].fields == {}
    for name, config in bench.CONFIGS.items():
        if config.peer is not None:
            assert config.peer == "tpe" and not config.fields and config.prior is None, name
            continue
        request = bench.request_for(config.fields, 3, args, "synthetic")
        for field, value in config.fields.items():
            assert getattr(request, field) == value, (name, field)
        if config.prior is not None:
            assert bench.CONFIGS[config.prior].prior is None and bench.CONFIGS[config.prior].peer is None, name
    warm = [name for name, c in bench.CONFIGS.items() if c.fields.get("warm_start")]
    assert warm and all(bench.CONFIGS[name].prior for name in warm)  # a warm start has a search to start from
    assert {"random", "tpe", "predictor", "sampled", "prune"} <= set(bench.CONFIGS)


def test_searches_run_seed_by_seed_every_configuration_in_table_order():
    todo = bench.order(["default", "tpe", "warm"], 2)
    assert todo == [("default", 0), ("tpe", 0), ("warm", 0), ("default", 1), ("tpe", 1), ("warm", 1)]


ARGS = {"generations": 1, "children": 2, "epochs": 1, "retrain_epochs": 1, "images": 120, "multipliers": [0.5],
        "shares": [0.5], "tpe_startup": 10}


@pytest.mark.slow
def test_a_warm_started_search_and_the_tpe_baseline_run_end_to_end_with_their_budgets(tmp_path):
    warm = bench.run_search("warm", 0, ARGS, str(tmp_path))
    assert warm["prior"]["seed"] == bench.PRIOR_SEED and warm["prior"]["runs"][0]["budget"]["total"] > 0
    (run,) = warm["runs"]
    assert run["planned"] == 2 * run["retrained"]["n_train"]  # 1 generation × 2 children × 1 epoch
    assert run["budget"]["total"] <= run["planned"] and run["counts"]["trained"] + run["counts"]["taken"] == 2
    assert [p["share"] for p in run["checkpoints"]] == [0.5, None]
    assert run["checkpoints"][-1]["canonical"] == run["best"]
    assert run["checkpoints"][-1]["test_mean"] == run["retrained"]["test_accuracy"]["mean"]
    tpe = bench.run_search("tpe", 0, ARGS, str(tmp_path))
    (run,) = tpe["runs"]
    assert run["tpe"]["trained"] == run["counts"]["trained"] == 2
    assert run["tpe"]["proposals"] == run["tpe"]["trained"] + run["tpe"]["infeasible"] + run["tpe"]["repeated"]
    assert run["budget"]["total"] == run["planned"] and run["retrained"]["test_accuracy"]["mean"] is not None


def _record(tmp_path, **settings):
    args = {**ARGS, **settings}
    path = tmp_path / "cost-earlier.json"
    path.write_text(json.dumps({"benchmark": "cost", "commit": "abc", "dirty": False, "started_utc": "t",
                                "command": ["python", "-m", "benchmarks.bench_cost"], "settings": args,
                                "searches": [{"config": "default", "seed": 0, "runs": []},
                                             {"config": "random", "seed": 0, "runs": [], "from": "cost-first.json"}]}))
    return path


def test_a_resumed_record_keeps_its_searches_marked_with_their_file_and_they_are_not_run_again(tmp_path):
    searches, origin = bench.resumed(_record(tmp_path), ARGS)
    assert [(s["config"], s["from"]) for s in searches] == [("default", "cost-earlier.json"),
                                                            ("random", "cost-first.json")]
    assert origin["file"] == "cost-earlier.json" and origin["commit"] == "abc"
    done = {(s["config"], s["seed"]) for s in searches}
    assert bench.order(["default", "random", "tpe"], 2, done) == [("tpe", 0), ("default", 1), ("random", 1),
                                                                  ("tpe", 1)]


def test_a_record_run_with_other_settings_is_refused_naming_the_setting(tmp_path):
    with pytest.raises(ValueError, match="its epochs is 3, this run's 1"):
        bench.resumed(_record(tmp_path, epochs=3), ARGS)
