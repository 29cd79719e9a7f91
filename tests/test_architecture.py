"""The package map holds (docs/DESIGN.md): who imports whom, one state vocabulary, one writer of state.

These read the source (``ast``), so a rule broken anywhere in a package fails here, not
only on the paths other tests happen to run.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from enum import StrEnum
from pathlib import Path

import pytest

from core import states
from core.db.models import Base
from core.states import CandidateStatus, MeasurementStatus, SearchStatus
from core.transitions import LIFECYCLES
from server.dashboard.vocabulary import vocabulary

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("affnas", "board_agent", "core", "search_space", "server", "worker")
STATE_MODULE = ROOT / "core" / "states.py"
TRANSITIONS = ROOT / "core" / "transitions.py"
PLANNER = ROOT / "core" / "planner"
STATE_ENUMS = {obj for obj in vars(states).values() if isinstance(obj, type) and issubclass(obj, StrEnum)
               and obj.__module__ == states.__name__}
STATUS_VALUES = {member.value for enum in STATE_ENUMS for member in enum}
"""Every value of every state enum of core.states."""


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
    ("core", {"server", "worker", "board_agent", "affnas", "torch", *TFLITE_EXTRA}),
    ("server", {"worker", "board_agent", "affnas", "torch", *TFLITE_EXTRA}),
    ("worker", {"server", "board_agent", "affnas"}),
    ("board_agent", {"server", "worker", "affnas", "torch", *TFLITE_EXTRA}),
    ("search_space", {"core", "server", "worker", "board_agent", "affnas", *TFLITE_EXTRA}),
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


SQL_STATUS_WRITE = re.compile(r"\bset\b[^;]*\bstatus\s*=", re.IGNORECASE | re.DOTALL)
"""SQL text that sets a status (``UPDATE … SET status = …``)."""


def _status_writes(tree: ast.AST) -> Iterator[int]:
    """Lines that set a status other than through :func:`core.transitions.transition`.

    ``x.status = …`` (and ``setattr(x, "status", …)``), ``.values(status=…)`` or
    ``.values({"status": …})``, a ``{"status": …}`` dict in a module that builds UPDATE
    statements (it would be passed as ``**values``), and SQL text that sets a status.
    """
    builds_updates = any(isinstance(node, ast.ImportFrom) and node.module == "sqlalchemy"
                         and any(n.name == "update" for n in node.names) for node in ast.walk(tree))
    for node in ast.walk(tree):
        if _writes_a_status(node, builds_updates):
            yield getattr(node, "lineno", 0)


def _writes_a_status(node: ast.AST, builds_updates: bool) -> bool:
    if isinstance(node, ast.Assign | ast.AugAssign | ast.AnnAssign):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        return any(isinstance(t, ast.Attribute) and t.attr == "status" for t in targets)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "values":
        return any(k.arg == "status" for k in node.keywords) or any(
            isinstance(a, ast.Dict) and _has_status_key(a) for a in node.args)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "setattr":
        return len(node.args) > 1 and isinstance(node.args[1], ast.Constant) and node.args[1].value == "status"
    if isinstance(node, ast.Dict):
        return builds_updates and _has_status_key(node)
    return isinstance(node, ast.Constant) and isinstance(node.value, str) and bool(SQL_STATUS_WRITE.search(node.value))


def _has_status_key(node: ast.Dict) -> bool:
    return any(isinstance(k, ast.Constant) and k.value == "status" for k in node.keys)


def test_every_status_write_goes_through_the_transition_function():
    writers = [f"{path.relative_to(ROOT)}:{line}" for path in modules(*PACKAGES, "migrations") if path != TRANSITIONS
               for line in _status_writes(ast.parse(path.read_text(encoding="utf-8")))]
    assert writers == []


@pytest.mark.parametrize("source", [
    "run.status = RunStatus.FAILED",
    "setattr(run, 'status', RunStatus.FAILED)",
    "session.execute(update(Run).where(Run.id == 1).values(status=RunStatus.FAILED))",
    "session.execute(update(Run).values({'status': RunStatus.FAILED}))",
    "from sqlalchemy import update\nvalues = {'status': RunStatus.FAILED, 'error': 'x'}",
    "session.execute(text('UPDATE runs SET error = NULL, status = :s WHERE id = :id'))",
])
def test_the_status_write_scan_is_not_blind(source):
    """Each way of writing a status the scan above looks for is found (the planner's old style among them)."""
    assert list(_status_writes(ast.parse(source))) != []


def test_only_the_planner_calls_the_transition_function():
    callers = [str(path.relative_to(ROOT)) for path in modules(*PACKAGES) if PLANNER not in path.parents
               and path != TRANSITIONS and "core.transitions" in imported(path)]
    assert callers == []


def test_the_planner_writes_statuses_through_the_transition_function():
    calls = [path.name for path in PLANNER.rglob("*.py") for node in ast.walk(ast.parse(path.read_text()))
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "transition"]
    assert len(calls) >= 15 and {"work.py", "runs.py", "searches.py", "generations.py", "rungs.py",
                                 "measurements.py"} <= set(calls)


def test_sql_updates_are_issued_by_the_planner_only():
    """Besides status columns: every ``update(...)`` statement of the product lives in the planner (and the
    transition function)."""
    users = []
    for path in modules(*PACKAGES):
        if PLANNER in path.parents or path == TRANSITIONS:
            continue
        if "update" in {n.name for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                        if isinstance(node, ast.ImportFrom) and node.module == "sqlalchemy" for n in node.names}:
            users.append(str(path.relative_to(ROOT)))
    assert users == []


ORCHESTRATOR = ROOT / "core" / "orchestrator.py"
PLANNER_READS = {"NewSearch", "eta_of", "rungs_of", "unstarted_searches", "waiting_jobs", "stale_jobs", "gives_up",
                 "objective_of", "trained_candidates", "contenders", "start_genome"}
"""What a module besides the orchestrator may take from the planner: the type of a new search, and reads
(a rung's epochs; the reconciler's queries of what is waiting, stale or unstarted; a search's objective, and a
run's trained candidates as it ranks them, for the front; the genome a run's first children grew from, for a
candidate's page). Every writer is the orchestrator's to call, in its transaction."""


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


# -- the transition table covers every enum, the inserts, and the dashboard's scripts ---------------------------
STATIC = ROOT / "server" / "dashboard" / "static"


def test_every_state_enum_has_a_lifecycle():
    assert {lifecycle.enum for lifecycle in LIFECYCLES.values()} == STATE_ENUMS


def test_every_status_column_has_the_lifecycle_of_its_enum():
    columns = {table.name: table.c.status.type.enum for table in Base.metadata.tables.values() if "status" in table.c}
    assert {name: LIFECYCLES[name].enum for name in columns} == columns
    assert set(columns) == {name for name in LIFECYCLES if "." not in name}  # the TFLite export lives in JSON


@pytest.mark.parametrize("name", sorted(LIFECYCLES))
def test_every_state_is_reachable_and_every_move_stays_in_its_enum(name):
    lifecycle = LIFECYCLES[name]
    moved = set(lifecycle.sources) | {s for froms in lifecycle.sources.values() for s in froms}
    assert lifecycle.initial | moved <= set(lifecycle.enum)
    assert lifecycle.initial | set(lifecycle.sources) == set(lifecycle.enum)  # each state: written, or reached
    assert all(to not in froms for to, froms in lifecycle.sources.items())


def _inserted_statuses(tree: ast.AST) -> Iterator[tuple[int, str, str]]:
    """``(line, table, value)`` for every ``Model(..., status=Enum.MEMBER)`` (both branches of a conditional)."""
    tables = {mapper.class_.__name__: mapper.local_table.name for mapper in Base.registry.mappers}
    tables["_candidate_row"] = "candidates"  # the planner's one builder of candidate rows
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in tables):
            continue
        for keyword in node.keywords:
            if keyword.arg != "status":
                continue
            values = [keyword.value.body, keyword.value.orelse] if isinstance(keyword.value, ast.IfExp) else [
                keyword.value]
            for value in values:
                spelled_as = ast.unparse(value)
                enum_name, _, member = spelled_as.partition(".")
                enum = getattr(states, enum_name, None)
                yield node.lineno, tables[node.func.id], (enum[member].value if enum and member in enum.__members__
                                                          else f"<not a member: {spelled_as}>")


def test_rows_are_created_only_in_an_initial_state():
    found = [(f"{path.relative_to(ROOT)}:{line}", table, value) for path in modules(*PACKAGES)
             for line, table, value in _inserted_statuses(ast.parse(path.read_text(encoding="utf-8")))]
    assert len(found) >= 8  # not blind: searches, runs, generations (open and closed), candidates, finals, boards
    assert [(where, table, value) for where, table, value in found
            if value not in {s.value for s in LIFECYCLES[table].initial}] == []


def _js_sources() -> dict[str, str]:
    """Every script of the dashboard, comments removed."""
    return {path.name: re.sub(r"/\*.*?\*/|(?<![:\"'])//[^\n]*", "", path.read_text(encoding="utf-8"), flags=re.DOTALL)
            for path in sorted(STATIC.glob("*.js"))}


def test_the_dashboards_scripts_spell_no_status():
    """They take every status from the vocabulary (server.dashboard.vocabulary), never a literal."""
    literals = re.compile(r"""(["'`])([a-z_]+)\1""")
    found = [f"{name}: {match.group(0)}" for name, text in _js_sources().items()
             for match in literals.finditer(text) if match.group(2) in STATUS_VALUES]
    assert found == []


def test_the_dashboards_scripts_name_only_members_of_the_enums():
    groups = {key: value for key, value in vocabulary().items() if isinstance(value, dict)
              and set(value.values()) <= STATUS_VALUES}
    assert {"candidate", "search", "tflite"} <= set(groups)
    used: list[tuple[str, str, str]] = []
    for name, text in _js_sources().items():
        aliases = {alias: group for alias, group in re.findall(r"const (\w+) = V\.(\w+);", text) if group in groups}
        used += [(name, group, member) for group, member in re.findall(r"\bV\.(\w+)\.(\w+)", text) if group in groups]
        used += [(name, aliases[alias], member) for alias, member in re.findall(r"\b(\w+)\.(\w+)", text)
                 if alias in aliases]
    assert len(used) >= 10  # not blind
    assert [(name, group, member) for name, group, member in used if member not in groups[group]] == []


def test_the_stylesheet_colours_only_statuses_and_every_badge_status():
    coloured = set(re.findall(r"\.status-([a-z_]+)", (STATIC / "style.css").read_text(encoding="utf-8")))
    assert coloured <= STATUS_VALUES
    badged = {s.value for enum in (SearchStatus, CandidateStatus, MeasurementStatus) for s in enum}
    assert badged <= coloured
