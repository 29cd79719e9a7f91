"""Small modules with one job: no file over 400 lines outside migrations and tests, no function over 80.

Counted over the files git tracks (a stray local file does not fail a run): Python, the dashboard's
JavaScript and CSS, shell scripts; ``migrations/`` and ``tests/`` are left out.
"""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 80
SOURCES = ("*.py", "*.js", "*.css", "scripts/*")
LEFT_OUT = ("migrations/", "tests/")


def tracked() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "--", *SOURCES], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.split()
    return [ROOT / name for name in listed if not name.startswith(LEFT_OUT) and (ROOT / name).is_file()]


def test_the_scan_sees_the_sources() -> None:
    names = {p.relative_to(ROOT).as_posix() for p in tracked()}
    assert {"server/main.py", "search_space/genome.py", "scripts/test"} <= names
    assert not any(name.startswith(LEFT_OUT) for name in names)


def test_no_file_is_over_400_lines() -> None:
    long = {p.relative_to(ROOT).as_posix(): n for p in tracked()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_FILE_LINES}
    assert long == {}


@pytest.mark.parametrize("package", ["affnas", "board_agent", "core", "search_space", "server", "worker"])
def test_no_function_is_over_80_lines(package: str) -> None:
    long = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno is not None:
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"] = lines
    assert long == {}
