"""The Dockerfile and .dockerignore, checked as files (no Docker engine runs in the tests)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.specifiers import SpecifierSet

ROOT = Path(__file__).resolve().parents[1]
CPU_INDEX = "https://download.pytorch.org/whl/cpu"


@pytest.fixture(scope="module")
def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) pairs, comments dropped and continuation lines joined."""
    text = (ROOT / "Dockerfile").read_text()
    lines = [line for line in text.splitlines() if not line.lstrip().startswith("#")]
    joined = re.sub(r"\\\n", " ", "\n".join(lines))
    result = []
    for line in joined.splitlines():
        if line.strip():
            keyword, _, args = line.strip().partition(" ")
            result.append((keyword.upper(), args.strip()))
    return result


def _args(instructions: list[tuple[str, str]], keyword: str) -> list[str]:
    return [args for kw, args in instructions if kw == keyword]


def test_base_image_satisfies_requires_python(instructions: list[tuple[str, str]]) -> None:
    [base] = _args(instructions, "FROM")
    assert base == "python:3.11-slim"
    requires = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    assert "3.11" in SpecifierSet(requires)


def test_installs_the_project_with_the_cpu_torch_index(instructions: list[tuple[str, str]]) -> None:
    runs = " ".join(_args(instructions, "RUN"))
    assert re.search(r"pip install [^&]*\s\.(\s|$)", runs), "the project is installed with `pip install .`"
    resolving = [c for c in re.findall(r"pip install [^&]*", runs) if "--no-deps" not in c]
    assert resolving, "no pip install resolves the dependencies"
    for command in resolving:
        assert f"--extra-index-url {CPU_INDEX}" in command, f"CPU torch index missing: {command}"


def test_dependency_layer_installs_the_pyproject_pins(instructions: list[tuple[str, str]], tmp_path: Path) -> None:
    """The requirements the image installs first are exactly pyproject's dependencies."""
    runs = " ".join(_args(instructions, "RUN"))
    match = re.search(r'python -c "([^"]+)"\s*>\s*(\S+)', runs)
    assert match, "expected the dependencies to be read from pyproject.toml with python -c"
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    result = subprocess.run([sys.executable, "-c", match[1]], cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f"-r {match[2]}" in runs
    dependencies = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert result.stdout.splitlines() == dependencies
    assert any(d.startswith("torch==") for d in dependencies)


def test_runs_as_a_non_root_user(instructions: list[tuple[str, str]]) -> None:
    users = _args(instructions, "USER")
    assert users, "no USER: the container would run as root"
    assert users[-1].split(":")[0] not in ("root", "0")
    keywords = [kw for kw, _ in instructions]
    assert keywords.index("USER") > max(i for i, kw in enumerate(keywords) if kw == "RUN"), (
        "switch user after the installing RUN steps"
    )


def test_data_dir_is_a_volume(instructions: list[tuple[str, str]]) -> None:
    env = " ".join(_args(instructions, "ENV"))
    assert re.search(r"(^|\s)AFFNAS_DATA_DIR=/data(\s|$)", env)
    volumes = [
        v
        for args in _args(instructions, "VOLUME")
        for v in (json.loads(args) if args.startswith("[") else args.split())
    ]
    assert "/data" in volumes


def test_entrypoint_is_affnas(instructions: list[tuple[str, str]]) -> None:
    [entrypoint] = _args(instructions, "ENTRYPOINT")
    assert json.loads(entrypoint) == ["affnas"], "exec form, so that affnas gets the container's signals"


def test_dockerignore_keeps_local_state_out_of_the_build() -> None:
    patterns = {
        line.strip().rstrip("/")
        for line in (ROOT / ".dockerignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    }
    for needed in (".venv", ".git", ".affnas", "*.egg-info"):
        assert needed in patterns, f".dockerignore must exclude {needed}"
    assert patterns & {"__pycache__", "**/__pycache__"}
    assert not patterns & {"pyproject.toml", "affnas", "server", "worker", "search_space", "migrations"}


def test_the_installed_package_carries_the_dashboards_files() -> None:
    """A non-editable install (the image's ``pip install .``) gets every static file the dashboard serves."""
    import fnmatch

    from server.dashboard.assets import STATIC_DIR

    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    patterns = package_data["server.dashboard"]
    files = [p.relative_to(STATIC_DIR.parent).as_posix() for p in STATIC_DIR.iterdir()]
    assert files and all(any(fnmatch.fnmatch(f, pattern) for pattern in patterns) for f in files), files
