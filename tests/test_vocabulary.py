"""One vocabulary: what tests and benchmarks share lives in ``testkit/`` (never in the product); names spelled once.

These read the source (``ast``), as tests/test_architecture.py does.
"""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = tuple(p.rstrip("*") for p in tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
                ["tool"]["setuptools"]["packages"]["find"]["include"] if p.rstrip("*") != "migrations")
"""The product's packages, as pyproject.toml installs them (migrations aside: Alembic's scripts)."""


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _importers(packages: tuple[str, ...], forbidden: set[str]) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for package in packages:
        for path in sorted((ROOT / package).rglob("*.py")):
            names = sorted(n for n in _imports(path) if n.split(".")[0] in forbidden)
            if names:
                found[str(path.relative_to(ROOT))] = names
    return found


def test_benchmarks_and_testkit_never_import_the_test_suite():
    assert _importers(("benchmarks", "testkit"), {"tests"}) == {}


def test_the_product_never_imports_tests_or_testkit():
    assert _importers(PRODUCT, {"tests", "testkit", "benchmarks"}) == {}


def test_testkit_is_not_installed_with_the_product():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    include = config["tool"]["setuptools"]["packages"]["find"]["include"]
    assert not [p for p in include if p.startswith(("testkit", "tests", "benchmarks"))]


# -- the classes ---------------------------------------------------------------------------------
CLASSES_MODULE = ROOT / "search_space" / "classes.py"
STATIC = ROOT / "server" / "dashboard" / "static"


def _int_keyed_dict_values(tree: ast.AST) -> set[int]:
    """Ids of the values of dicts keyed by integers: a dataset's own affordance names (``{1: "grasp", ...}``)."""
    return {id(value) for node in ast.walk(tree) if isinstance(node, ast.Dict)
            and node.keys and all(isinstance(k, ast.Constant) and isinstance(k.value, int) for k in node.keys)
            for value in node.values}


def test_class_names_are_spelled_only_in_search_space_classes():
    from search_space.classes import CLASS_NAMES

    found = []
    for package in PRODUCT:
        for path in sorted((ROOT / package).rglob("*.py")):
            if path == CLASSES_MODULE:
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"))
            datasets_own = _int_keyed_dict_values(tree)
            for node in ast.walk(tree):
                if isinstance(node, ast.Constant) and node.value in CLASS_NAMES and id(node) not in datasets_own:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value!r}")
                if isinstance(node, ast.Assign | ast.AnnAssign):
                    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                    names = {t.id for t in targets if isinstance(t, ast.Name)}
                    found += [f"{path.relative_to(ROOT)}:{node.lineno}: defines {n}"
                              for n in names & {"CLASS_NAMES", "NUM_CLASSES"}]
    names = "|".join(CLASS_NAMES)
    spelled = re.compile(rf"""["']({names})["']|\b({names})\s*:""")  # a string, or an object's key
    for path in sorted(STATIC.glob("*.js")):
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if spelled.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:80]}")
    assert found == []


def test_the_records_with_a_field_per_class_name_exactly_the_classes(tmp_path):
    from affnas.client import Accuracy
    from core.db.models import Candidate
    from core.results import ValAccuracy
    from core.settings import Settings
    from search_space.classes import ACCURACY_KEYS, CLASS_NAMES
    from server.dashboard.vocabulary import vocabulary
    from server.main import create_app

    assert tuple(ValAccuracy.model_fields) == ACCURACY_KEYS
    assert tuple(Accuracy.__annotations__) == ACCURACY_KEYS
    assert {c.name for c in Candidate.__table__.columns if c.name.startswith("val_acc_")} == {
        f"val_acc_{k}" for k in ACCURACY_KEYS}
    assert vocabulary()["classes"] == list(CLASS_NAMES)
    assert list(vocabulary()["class_colours"]) == list(ACCURACY_KEYS)
    app = create_app(Settings(data_dir=tmp_path, database_url=f"sqlite:///{tmp_path / 'affnas.db'}"))
    per_class = {name: set(schema["properties"]) for name, schema in app.openapi()["components"]["schemas"].items()
                 if set(schema.get("properties", {})) & set(CLASS_NAMES)}
    assert per_class, "no schema of the OpenAPI document has a field per class"
    expected = (set(CLASS_NAMES), set(ACCURACY_KEYS))
    assert {name: props for name, props in per_class.items() if props not in expected} == {}
