"""``affnas worker`` and ``affnas serve`` with ``AFFNAS_TRAINER=simulated``, run as the real console script: refused
(exit status 2, naming AFFNAS_ALLOW_SIMULATED) unless it is allowed, then they run; a trainer of no known name is
refused too; ``affnas status`` and ``affnas results`` say when a search's results are simulated."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from affnas.client_commands import SIMULATED_NOTE
from core.simulated import FINAL_SKIPPED
from server.store import Store
from testkit.waiting import wait_until
from tests.core.test_planner_simulated import simulated
from tests.support.cli import run as run_cli
from tests.support.planning import drive, hashed_result

AFFNAS = Path(sys.executable).parent / "affnas"
SIMULATED = {"AFFNAS_TRAINER": "simulated"}
ALLOWED = {**SIMULATED, "AFFNAS_ALLOW_SIMULATED": "true"}


@pytest.fixture
def env(tmp_path: Path, sqlite_url: str, redis_url: str) -> dict[str, str]:
    """A data directory, a migrated database and a Redis database of this test's, nothing else of the developer's."""
    base = {k: v for k, v in os.environ.items() if not k.startswith("AFFNAS_")}
    return {**base, "AFFNAS_DATA_DIR": str(tmp_path / "data"), "AFFNAS_DATABASE_URL": sqlite_url,
            "AFFNAS_REDIS_URL": redis_url, "AFFNAS_WORKER_NICE": "0"}


def affnas(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(AFFNAS), *args], env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("command", [("worker", "--burst"), ("serve", "--port", "1")])
@pytest.mark.parametrize("allow", [None, "false"])
def test_the_simulated_trainer_is_refused_unless_allowed(env: dict[str, str], command: tuple[str, ...],
                                                         allow: str | None) -> None:
    extra = {} if allow is None else {"AFFNAS_ALLOW_SIMULATED": allow}
    result = affnas({**env, **SIMULATED, **extra}, *command)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith(f"affnas {command[0]}: error: AFFNAS_TRAINER=simulated ")
    assert "set AFFNAS_ALLOW_SIMULATED=true" in result.stderr and result.stdout == ""


@pytest.mark.parametrize("command", [("worker", "--burst"), ("serve", "--port", "1")])
def test_a_trainer_of_no_known_name_is_refused_naming_the_variable(env: dict[str, str],
                                                                  command: tuple[str, ...]) -> None:
    result = affnas({**env, "AFFNAS_TRAINER": "tensorflow"}, *command)
    assert result.returncode == 2
    assert result.stderr.strip() == (f"affnas {command[0]}: error: AFFNAS_TRAINER: Input should be 'torch' or "
                                     "'simulated' (got 'tensorflow')")


def test_an_allowed_simulated_worker_runs_until_its_queue_is_empty(env: dict[str, str]) -> None:
    result = affnas({**env, **ALLOWED}, "worker", "--burst", "--name", "sim-1")
    assert result.returncode == 0, result.stderr


def test_an_allowed_simulated_serve_answers(env: dict[str, str], tmp_path: Path) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    log = tmp_path / "serve.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([str(AFFNAS), "serve", "--port", str(port)], env={**env, **ALLOWED}, stdout=out,
                                stderr=subprocess.STDOUT)
    try:
        wait_until(lambda: proc.poll() is None and httpx.get(f"http://127.0.0.1:{port}/api/v1/health",
                                                             timeout=2).status_code == 200,
                   lambda: f"affnas serve did not answer (exit {proc.poll()}):\n{log.read_text()}", 60,
                   interval_s=0.2, retry_on=(httpx.HTTPError,))
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)


def test_affnas_status_and_results_say_a_search_is_simulated(capsys: pytest.CaptureFixture[str], base: str,
                                                             team_key: str, store: Store) -> None:
    ids = []
    for seed in (7, 8):
        status, out, err = run_cli(capsys, "submit", "--url", base, "--key", team_key, "--dataset", "synthetic",
                                   "--multipliers", "0.5,1", "--generations", "1", "--children", "2", "--epochs", "1",
                                   "--seed", str(seed))
        assert status == 0, err
        ids.append(int(out.strip()))
    drive(store.session_factory, ids[0], simulated)
    drive(store.session_factory, ids[1], hashed_result)
    outputs = {}
    for search_id in ids:
        status, said, err = run_cli(capsys, "status", str(search_id), "--url", base, "--key", team_key)
        assert status == 0, err
        status, table, err = run_cli(capsys, "results", str(search_id), "--url", base, "--key", team_key)
        assert status == 0, err
        outputs[search_id] = (said, table.splitlines()[0])
    said, first_line = outputs[ids[0]]
    assert f"  {SIMULATED_NOTE}\n  reason: {FINAL_SKIPPED}\n" in said
    assert first_line.endswith("; SIMULATED results, not trained networks")
    said, first_line = outputs[ids[1]]
    assert "SIMULATED" not in said and "SIMULATED" not in first_line
