"""The registries of the search's concepts (search_space.registry): names, defaults, parameters."""

from __future__ import annotations

from dataclasses import dataclass
from typing import get_args

import pytest

from core.artifacts import TFLITE_ARTIFACTS, Precision
from search_space.arena import ARENA_ELEMENT_BYTES, TAIL_FIT, ArenaPrecision
from search_space.concepts import (
    ALL_STRATEGIES,
    CONSTRAINTS,
    FIDELITIES,
    PRECISIONS,
    REACHES,
    STRATEGIES,
    choosing_objectives,
    parameters,
)
from search_space.constraints import DEFAULT_CONSTRAINTS, constraints_problem, in_order
from search_space.registry import Registry, resolve_parameters, spoken


@dataclass(frozen=True)
class Thing:
    name: str


def test_the_built_in_names_in_order_the_first_the_default() -> None:
    assert (STRATEGIES.names(), STRATEGIES.default) == (("evolution", "random", "aging"), "evolution")
    assert (REACHES.names(), REACHES.default) == (("step", "resample"), "step")
    assert (FIDELITIES.names(), FIDELITIES.default) == (("full", "halving"), "full")
    assert (PRECISIONS.names(), PRECISIONS.default) == (("int8", "fp32"), "int8")
    assert CONSTRAINTS.names() == DEFAULT_CONSTRAINTS == ("latency", "sram", "flash")
    assert [(o.concept, o.owner, o.parameter.name) for o in parameters()] == [
        ("strategy", "aging", "population"), ("strategy", "aging", "sample_size"), ("fidelity", "halving", "eta"),
        ("objective", "pareto", "population"), ("objective", "pareto", "final_front")]
    assert ALL_STRATEGIES.names() == ("evolution", "random", "aging", "nsga2") and ALL_STRATEGIES.default == "evolution"
    assert choosing_objectives() == ("threshold",)


def test_a_name_is_registered_once_and_of_the_database_form() -> None:
    registry: Registry[Thing] = Registry("thing")
    assert registry.register(Thing("a_1")) == Thing("a_1") and "a_1" in registry
    with pytest.raises(ValueError, match="'a_1' is already registered"):
        registry.register(Thing("a_1"))
    for bad in ("", "A", "1a", "a-b", "a b", "a" * 17):
        with pytest.raises(ValueError, match="must match"):
            registry.register(Thing(bad))
    registry.register(Thing("b"))
    assert [t.name for t in registry] == ["a_1", "b"] and registry.default == "a_1"
    registry.unregister("a_1")
    assert registry.names() == ("b",)
    with pytest.raises(ValueError, match=r"^thing: must be one of b \(got 'a_1'\)$"):
        registry.get("a_1")


def test_aging_defaults_follow_the_children_and_halving_keeps_a_third() -> None:
    aging = STRATEGIES.get("aging")
    assert resolve_parameters(aging.parameters, {}, 2) == {"population": 8, "sample_size": 2}
    assert resolve_parameters(aging.parameters, {"population": 40}, 2) == {"population": 40, "sample_size": 10}
    assert resolve_parameters(aging.parameters, {"population": None, "sample_size": 3}, 1) == {
        "population": 4, "sample_size": 3}
    with pytest.raises(ValueError, match=r"sample_size: at most population \(4\), got 5"):
        aging.check({"population": 4, "sample_size": 5})
    halving = FIDELITIES.get("halving")
    assert resolve_parameters(halving.parameters, {}, 4) == {"eta": 3}
    assert halving.rungs(8, 4, {"eta": 3}) == (2, 8) and FIDELITIES.get("full").rungs(8, 4, {}) == (8,)


def test_what_each_strategy_says_of_itself() -> None:
    evolution, random_, aging = (STRATEGIES.get(n) for n in STRATEGIES.names())
    assert (evolution.one_parent, random_.one_parent, aging.one_parent) == (True, False, False)
    assert (evolution.inherits, random_.inherits, aging.inherits) == (True, False, True)
    assert (evolution.mutates, random_.mutates, aging.mutates) == (True, False, True)


def test_spoken_lists_as_pydantic_does() -> None:
    assert spoken(["a"], quote=True) == "'a'"
    assert spoken(["a", "b", "c"], quote=True) == "'a', 'b' or 'c'"
    assert spoken(["x", "y"], last="and") == "x and y"


def test_the_precision_types_agree_with_the_precision_registry() -> None:
    names = set(PRECISIONS.names())
    assert set(get_args(ArenaPrecision)) == names == set(ARENA_ELEMENT_BYTES) == set(TAIL_FIT)
    assert set(get_args(Precision)) == names == set(TFLITE_ARTIFACTS)


def test_a_searchs_constraints_are_distinct_registered_with_latency_and_kept_in_order() -> None:
    assert constraints_problem(["latency"]) is None and constraints_problem(["flash", "latency", "sram"]) is None
    assert constraints_problem([]) == "at least one constraint"
    assert constraints_problem(["sram", "flash"]) == "must include 'latency' (every run is its Flops threshold)"
    assert constraints_problem(["latency", "sram", "sram"]) == "duplicate constraints: 'sram'"
    with pytest.raises(ValueError, match=r"^constraint: must be one of latency, sram, flash \(got 'ram'\)$"):
        constraints_problem(["latency", "ram"])
    assert in_order(["flash", "latency"]) == ("latency", "flash")
    assert [c.name for c in CONSTRAINTS if c.required] == ["latency"]
