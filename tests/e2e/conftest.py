"""Fixtures of the end-to-end tests: a real stack per test (see :mod:`tests.e2e.stack`)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.e2e.stack import Stack, open_stack


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[Stack]:
    """A migrated PostgreSQL database, an empty Redis database, the API and a team; no workers yet."""
    with open_stack(tmp_path) as s:
        yield s
