"""The package map holds (docs/DESIGN.md): who imports whom, one state vocabulary, one writer of state.

These read the source (``ast``), so a rule broken anywhere in a package fails here, not
only on the paths other tests happen to run.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

from core.states import CandidateStatus, GenerationStatus, SearchStatus

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("affnas", "core", "search_space", "server", "worker")
STATE_MODULE = ROOT / "core" / "states.py"
PLANNER = ROOT / "core" / "planner"
STATUS_VALUES = {m.value for enum in (SearchStatus, CandidateStatus, GenerationStatus) for m in enum}


def modules(*packages: str) -> Iterator[Path]:
    for package in packages:
        yield from sorted((ROOT / package).rglob("*.py"))


def imported(path: Path) -> set[str]:
    """Every module ``path`` imports, at the top or inside a function."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _top(name: str) -> str:
    return name.split(".")[0]


TFLITE_EXTRA = {"tensorflow", "keras", "ai_edge_litert", "tflite_micro"}
"""The optional ``affnas[tflite]`` extra: only ``worker/tflite/`` imports it (lazily, by name: see
tests/server/test_no_torch.py for the process-level check)."""


@pytest.mark.parametrize(("package", "forbidden"), [
    ("core", {"server", "worker", "affnas", "torch", *TFLITE_EXTRA}),
    ("server", {"worker", "affnas", "torch", *TFLITE_EXTRA}),
    ("worker", {"server", "affnas"}),
    ("search_space", {"core", "server", "worker", "affnas", *TFLITE_EXTRA}),
])
def test_imports_follow_the_package_map(package, forbidden):
    offending = {str(path.relative_to(ROOT)): sorted(n for n in imported(path) if _top(n) in forbidden)
                 for path in modules(package)}
    assert {path: names for path, names in offending.items() if names} == {}


def test_only_the_builder_modules_of_search_space_import_torch():
    users = {path.name for path in modules("search_space") if any(_top(n) == "torch" for n in imported(path))}
    assert users == {"build.py", "modules.py"}


def test_status_values_are_spelled_only_in_the_state_module():
    found = []
    for path in modules(*PACKAGES, "benchmarks"):
        if path == STATE_MODULE:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in STATUS_VALUES:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value!r}")
    assert found == []


def _status_writes(tree: ast.AST) -> Iterator[int]:
    """Lines that set a ``status``: ``x.status = ...`` or ``.values(status=...)``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign | ast.AugAssign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Attribute) and t.attr == "status" for t in targets):
                yield node.lineno
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "values"
              and any(k.arg == "status" for k in node.keywords)):
            yield node.lineno


def test_only_the_planner_changes_a_status():
    writers = [f"{path.relative_to(ROOT)}:{line}" for path in modules(*PACKAGES)
               if PLANNER not in path.parents for line in _status_writes(ast.parse(path.read_text(encoding="utf-8")))]
    assert writers == []


def test_the_planner_is_found_changing_statuses():
    """The scan above is not blind: it finds the planner's own writes."""
    found = [line for path in PLANNER.rglob("*.py") for line in _status_writes(ast.parse(path.read_text()))]
    assert len(found) >= 10


def test_sql_updates_are_issued_by_the_planner_only():
    """Besides status columns: every ``update(...)`` statement of the product lives in the planner."""
    users = []
    for path in modules(*PACKAGES):
        if PLANNER in path.parents:
            continue
        if "update" in {n.name for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                        if isinstance(node, ast.ImportFrom) and node.module == "sqlalchemy" for n in node.names}:
            users.append(str(path.relative_to(ROOT)))
    assert users == []


ORCHESTRATOR = ROOT / "core" / "orchestrator.py"
PLANNER_READS = {"NewSearch", "eta_of", "rungs_of", "unstarted_searches", "waiting_jobs", "stale_jobs", "gives_up"}
"""What a module besides the orchestrator may take from the planner: the type of a new search, and reads
(a rung's epochs; the reconciler's queries of what is waiting, stale or unstarted). Every writer is the
orchestrator's to call, in its transaction."""


def planner_names(tree: ast.AST) -> set[str]:
    """The names a module takes from :mod:`core.planner`: ``from core.planner[.x] import name`` and, after
    ``from core import planner`` or ``import core.planner``, every ``planner.name`` it reads."""
    names: set[str] = set()
    aliases: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "core.planner" or node.module.startswith("core.planner."):
                names |= {alias.name for alias in node.names}
            elif node.module == "core":
                aliases |= {alias.asname or alias.name for alias in node.names if alias.name == "planner"}
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "core.planner" or alias.name.startswith("core.planner."):
                    names.add(f"import {alias.name}")  # a whole-module import: its uses cannot be told apart
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
            names.add(node.attr)
    return names


def test_every_write_enters_through_the_orchestrator():
    """One door: outside the planner and the orchestrator, product code calls no planner writer itself."""
    writers = {}
    for path in modules(*PACKAGES):
        if PLANNER in path.parents or path == ORCHESTRATOR:
            continue
        used = planner_names(ast.parse(path.read_text(encoding="utf-8"))) - PLANNER_READS
        if used:
            writers[str(path.relative_to(ROOT))] = sorted(used)
    assert writers == {}


def test_the_door_scan_sees_the_orchestrator_calling_writers():
    """The scan above is not blind: it finds the writers the orchestrator calls, and a search created in server/
    the way the store used to would be caught."""
    assert {"create_search", "start_search", "cancel_search", "finish", "claim"} <= planner_names(
        ast.parse(ORCHESTRATOR.read_text(encoding="utf-8")))
    second_door = ("from core import planner\n\n"
                   "def create(session, new):\n    return planner.create_search(session, new)\n")
    assert planner_names(ast.parse(second_door)) - PLANNER_READS == {"create_search"}
    assert planner_names(ast.parse("from core.planner.work import finish\n")) - PLANNER_READS == {"finish"}
