"""`affnas worker-token create|list|revoke` through the command line's entry point, on PostgreSQL."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from core.datasets.transfer import URL_PATH
from core.settings import get_settings
from server.main import create_app
from server.store.workers import TOKEN_PREFIX, TOKEN_PREFIX_CHARS
from tests.support.cli import run

UNKNOWN = "0" * 64

pytestmark = pytest.mark.parametrize("db_url", ["postgresql"], indirect=True)  # the store runs on both elsewhere


@pytest.fixture
def affnas(settings, capsys, monkeypatch) -> Iterator[Callable[..., Any]]:
    """``affnas ARGV`` in this process with the test's database and data directory in the environment."""
    monkeypatch.setenv("AFFNAS_DATABASE_URL", settings.resolved_database_url)
    monkeypatch.setenv("AFFNAS_DATA_DIR", str(settings.data_dir))
    get_settings.cache_clear()

    class Result:
        def __init__(self, argv: tuple[str, ...]) -> None:
            self.returncode, self.stdout, self.stderr = run(capsys, *argv)

    yield lambda *argv: Result(argv)
    get_settings.cache_clear()


def test_a_created_token_opens_the_worker_route_until_revoked(settings, orchestrator, team_key, affnas):
    created = affnas("worker-token", "create", "--name", "gpu-host-2")
    assert created.returncode == 0, created.stderr
    token = created.stdout.splitlines()[-1]
    assert token.startswith(TOKEN_PREFIX) and " " not in token and len(token) > 40
    assert "AFFNAS_WORKER_TOKEN" in created.stdout

    listed = affnas("worker-token", "list").stdout
    assert f"gpu-host-2\t{token[:TOKEN_PREFIX_CHARS]}…" in listed and token not in listed
    with TestClient(create_app(settings, orchestrator=orchestrator)) as client:
        def fetch(bearer: str) -> int:
            return client.get(URL_PATH.format(snapshot=UNKNOWN), headers={"Authorization": f"Bearer {bearer}"}
                              ).status_code

        assert (fetch(token), fetch(team_key)) == (404, 403)  # let in (nothing at that snapshot); a team key is not
        revoked = affnas("worker-token", "revoke", token[:TOKEN_PREFIX_CHARS])
        assert revoked.returncode == 0 and "revoked worker token 1 'gpu-host-2'" in revoked.stdout, revoked.stderr
        assert fetch(token) == 401
    assert "\trevoked " in affnas("worker-token", "list").stdout
    again = affnas("worker-token", "revoke", "1")
    assert again.returncode == 2 and "no live worker token matches '1'" in again.stderr


def test_bad_arguments_exit_2_and_write_nothing(affnas):
    for name in ("", " ", "x" * 101, "tab\there"):
        bad = affnas("worker-token", "create", "--name", name)
        assert bad.returncode == 2 and "--name" in bad.stderr and bad.stdout == ""
    assert affnas("worker-token", "revoke", "affnas_wt_nothing").returncode == 2
    assert affnas("worker-token", "frobnicate").returncode == 2  # argparse's own
    assert affnas("worker-token", "list").stdout == "(no worker tokens)\n"
