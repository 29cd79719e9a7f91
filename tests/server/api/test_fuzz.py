"""Fuzzing: schemathesis against the live OpenAPI document of a real `affnas serve`, with a team key.

Every check schemathesis has runs (server errors, undocumented statuses, response schemas,
content types, headers, methods, auth, negative data...) but ``positive_data_acceptance``:
the API refuses schema-valid searches that could not run (an unknown dataset, more children
than the start genome has mutations under a threshold) with a 422 by design (CONTRACT §4),
which no JSON Schema can express. Invalid data may also be refused with a 413, when it is
over the body limit (a list of more calibration measurements than allowed, CONTRACT §5).
The run is bounded in time and seeded, so a failure replays; ``AFFNAS_FUZZ_SECONDS`` and
``AFFNAS_FUZZ_SEED`` change both.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from testkit.livehttp import wait_for
from testkit.services import free_port

pytestmark = pytest.mark.slow

AFFNAS = Path(sys.executable).parent / "affnas"
SCHEMATHESIS = Path(sys.executable).parent / "schemathesis"
SECONDS = os.environ.get("AFFNAS_FUZZ_SECONDS", "90")
SEED = os.environ.get("AFFNAS_FUZZ_SEED", "20261214")
CONFIG = """\
[checks.negative_data_rejection]
expected-statuses = ["400", "401", "403", "404", "405", "406", "409", "413", "415", "422", "428", "429", "5xx"]
"""

REQUEST_TIMEOUT_S = 60
"""Schemathesis' 10 s default read timeout would make a slow answer a failure. This test looks for
server errors and undocumented answers, not speed: a POST of a random or aging search with many
children under a small threshold plans its first generations in the request, and took over 10 s
on a busy host."""


@pytest.mark.parametrize("db_url", ["postgresql"], indirect=True)
def test_no_server_error_and_no_undocumented_answer(settings, tmp_path):
    env = {**os.environ, "AFFNAS_DATABASE_URL": settings.resolved_database_url,
           "AFFNAS_REDIS_URL": str(settings.redis_url), "AFFNAS_DATA_DIR": str(settings.data_dir)}
    key = subprocess.run([str(AFFNAS), "team", "create", "fuzzers"], env=env, capture_output=True, text=True,
                         check=True).stdout.splitlines()[-1]
    port = free_port()
    config = tmp_path / "schemathesis.toml"
    config.write_text(CONFIG)
    log = (tmp_path / "serve.log").open("w")
    server = subprocess.Popen([str(AFFNAS), "serve", "--port", str(port)], env=env, stdout=log,
                              stderr=subprocess.STDOUT)
    try:
        wait_for(f"http://127.0.0.1:{port}/api/v1/health")
        run = subprocess.run(
            [str(SCHEMATHESIS), "--config-file", str(config), "run", f"http://127.0.0.1:{port}/openapi.json",
             "--header",
             f"Authorization: Bearer {key}", "--checks", "all", "--exclude-checks", "positive_data_acceptance",
             "--max-time", SECONDS, "--workers", "1", "--seed", SEED, "--no-color",
             "--request-timeout", str(REQUEST_TIMEOUT_S)],
            capture_output=True, text=True, timeout=int(SECONDS) * 3 + 120, cwd=tmp_path,
        )
    finally:
        server.terminate()
        server.wait(timeout=20)
        log.close()
    output = run.stdout + run.stderr
    print(output[-3000:])
    assert run.returncode == 0, output[-6000:]
    assert " 5xx" not in output.replace("Expected: 2xx, 3xx, 401, 403, 404, 409, 429, 5xx", "")
    server_log = (tmp_path / "serve.log").read_text()
    assert "Traceback" not in server_log, server_log[-4000:]
