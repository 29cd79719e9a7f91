"""Browser tests without Chromium: a bare ``pytest`` skips them with one line; ``scripts/test`` fails them.

Runs pytest on one browser test in a subprocess, with ``AFFNAS_CHROMIUM`` pointing nowhere
(``AFFNAS_REQUIRE_BROWSER=1`` is what ``scripts/test`` sets).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ONE_BROWSER_TEST = "tests/server/dashboard/test_browser.py::test_sign_out_forgets_the_key"


def _pytest_without_chromium(tmp_path: Path, *, required: bool) -> subprocess.CompletedProcess[str]:
    environment = {k: v for k, v in os.environ.items() if k != "AFFNAS_REQUIRE_BROWSER"}
    environment["AFFNAS_CHROMIUM"] = str(tmp_path / "no-chromium")
    if required:
        environment["AFFNAS_REQUIRE_BROWSER"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", ONE_BROWSER_TEST, "-q", "-p", "no:cacheprovider", "-rs"],
                          cwd=ROOT, env=environment, capture_output=True, text=True, timeout=300)


def test_browser_tests_are_marked_and_the_marker_is_registered():
    text = (ROOT / "tests" / "server" / "dashboard" / "test_browser.py").read_text(encoding="utf-8")
    assert "pytestmark = pytest.mark.browser" in text
    assert "browser:" in (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert "export AFFNAS_REQUIRE_BROWSER=1" in (ROOT / "scripts" / "test").read_text(encoding="utf-8")


@pytest.mark.slow  # two pytest runs in subprocesses: about 30 s
def test_without_chromium_a_bare_pytest_skips_them_with_the_reason(tmp_path):
    run = _pytest_without_chromium(tmp_path, required=False)
    assert run.returncode == 0, run.stdout[-3000:]
    assert "1 skipped" in run.stdout
    reason = f"no Chromium at {tmp_path / 'no-chromium'}: run scripts/browser, or set AFFNAS_CHROMIUM"
    assert f"SKIPPED [1] tests/server/dashboard/test_browser.py: {reason}" in run.stdout


@pytest.mark.slow
def test_without_chromium_scripts_test_fails_them(tmp_path):
    run = _pytest_without_chromium(tmp_path, required=True)
    assert run.returncode != 0
    assert "1 error" in run.stdout and "no Chromium at" in run.stdout, run.stdout[-3000:]
