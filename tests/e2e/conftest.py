"""Fixtures of the end-to-end tests: a real stack per test (see :mod:`testkit.stack`)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from testkit.stack import Stack, open_stack


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[Stack]:
    """A migrated PostgreSQL database, an empty Redis database, the API and a team; no workers yet."""
    with open_stack(tmp_path) as s:
        yield s
