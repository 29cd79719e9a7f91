"""What the command-line client's tests share: no ``AFFNAS_URL``/``AFFNAS_KEY`` of the developer's, a live server
on the test's database (``base``); :func:`tests.support.cli.run` runs ``affnas ARGV`` in this process."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from server.main import create_app
from testkit.livehttp import serve_in_thread


@pytest.fixture(autouse=True)
def _no_client_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """The developer's own ``AFFNAS_URL``/``AFFNAS_KEY`` must not reach these tests."""
    monkeypatch.delenv("AFFNAS_URL", raising=False)
    monkeypatch.delenv("AFFNAS_KEY", raising=False)


@pytest.fixture
def base(settings, orchestrator) -> Iterator[str]:
    """URL of a live server on this test's database."""
    with serve_in_thread(create_app(settings, orchestrator=orchestrator)) as url:
        yield url

