"""The demo runs the configuration the newest committed cost benchmark shows best, and says so with its figure."""

from __future__ import annotations

import json
from typing import Any

from affnas.demo import DEMO_BASIS, DEMO_BASIS_FIGURE, DEMO_BASIS_RECORD, DEMO_PRIOR, DEMO_SEARCH, _prior_body
from benchmarks.bench_cost import CONFIGS, PRIOR_SEED, request_for
from benchmarks.records import RESULTS
from benchmarks.table_cost import best_configuration, demo_figure
from server.schemas.searches import SearchRequest

SIZE = {"dataset", "flops_multipliers", "generations", "children", "epochs", "seed", "final_epochs"}
"""What the demo sizes for a short run on two cores; every other field of the request is the configuration."""


def _newest_cost_record() -> tuple[str, dict[str, Any]]:
    path = sorted(RESULTS.glob("cost-*.json"))[-1]
    return path.name, json.loads(path.read_text(encoding="utf-8"))


def _configuration(request: SearchRequest) -> dict[str, Any]:
    return {k: v for k, v in request.model_dump(mode="json").items() if k not in SIZE}


def test_the_demo_names_the_newest_finished_cost_record_and_its_best_configuration() -> None:
    name, record = _newest_cost_record()
    assert name == DEMO_BASIS_RECORD, f"a newer cost record: {name}; update affnas.demo.DEMO_BASIS*"
    assert record["finished"], f"{name} is a run that did not finish"
    assert best_configuration(record) == DEMO_BASIS
    assert demo_figure(record, DEMO_BASIS) == DEMO_BASIS_FIGURE


def test_the_demos_searches_are_the_configuration_and_its_prior_as_the_benchmark_ran_them() -> None:
    _, record = _newest_cost_record()
    config = CONFIGS[DEMO_BASIS]
    demo = SearchRequest(**DEMO_SEARCH)
    bench = request_for(config.fields, 0, record["settings"], "synthetic")
    assert _configuration(demo) == _configuration(bench)
    assert config.prior is not None  # the basis is a second search: the demo runs the first one too
    prior = SearchRequest(**_prior_body(DEMO_SEARCH))
    assert _configuration(prior) == _configuration(request_for(CONFIGS[config.prior].fields, 0, record["settings"],
                                                                "synthetic"))
    assert DEMO_PRIOR["seed_offset"] == PRIOR_SEED and prior.seed == demo.seed + PRIOR_SEED
    assert (demo.generations, demo.children, demo.epochs) == (prior.generations, prior.children, prior.epochs) == (
        record["settings"]["generations"], record["settings"]["children"], record["settings"]["epochs"])
