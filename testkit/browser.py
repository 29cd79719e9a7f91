"""Headless Chromium for the browser tests and the dashboard benchmark (the system's, not Playwright's download).

Under a bare ``pytest`` the tests marked ``browser`` skip with one line when Chromium (or
Playwright) is missing; ``scripts/test`` sets ``AFFNAS_REQUIRE_BROWSER=1``, and then they fail.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
from pathlib import Path

CHROMIUM = os.environ.get("AFFNAS_CHROMIUM", "/usr/bin/chromium")
"""Where Chromium is expected: ``/usr/bin/chromium`` (scripts/browser installs it) or ``AFFNAS_CHROMIUM``."""
REQUIRE_ENV = "AFFNAS_REQUIRE_BROWSER"


def chromium() -> str | None:
    """The Chromium executable, or None if there is none at :data:`CHROMIUM`."""
    return shutil.which(CHROMIUM) or (CHROMIUM if Path(CHROMIUM).is_file() else None)


def missing() -> str | None:
    """Why the browser tests cannot run here (one line), or None if they can."""
    if importlib.util.find_spec("playwright") is None:
        return "Playwright is not installed (pip install -e '.[dev]')"
    if chromium() is None:
        return f"no Chromium at {CHROMIUM}: run scripts/browser, or set AFFNAS_CHROMIUM"
    return None


def required() -> bool:
    """Whether a missing browser is a failure rather than a skip (``AFFNAS_REQUIRE_BROWSER=1``, set by scripts/test)."""
    return os.environ.get(REQUIRE_ENV, "") not in ("", "0")
