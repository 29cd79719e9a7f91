"""One vocabulary: what tests and benchmarks share lives in ``testkit/`` (never in the product); names spelled once.

These read the source (``ast``), as tests/test_architecture.py does.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("affnas", "core", "search_space", "server", "worker")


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
