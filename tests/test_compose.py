"""docker-compose.yml: no Docker engine runs in the tests, so the file itself is checked.

It parses; every affnas service runs real `affnas` commands (checked with the real CLI
parser); postgres, redis and api have healthchecks that the dependencies wait on; the
volumes are declared and mounted; the worker can be scaled; the environment uses the
CONTRACT's variable names and points at the compose services.
"""

from __future__ import annotations

import http.server
import re
import shlex
import shutil
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
import yaml
from sqlalchemy.engine import make_url

from affnas.cli import build_parser
from core.settings import Settings

ROOT = Path(__file__).resolve().parents[1]
COMPOSE_FILE = ROOT / "docker-compose.yml"
AFFNAS_SERVICES = ("api", "worker")


def _image_entrypoint() -> list[str]:
    """The Dockerfile's ENTRYPOINT (exec form), which services without `entrypoint` use."""
    for line in (ROOT / "Dockerfile").read_text().splitlines():
        if line.startswith("ENTRYPOINT "):
            return list(yaml.safe_load(line.removeprefix("ENTRYPOINT ")))
    raise AssertionError("Dockerfile has no ENTRYPOINT")


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    data = yaml.safe_load(COMPOSE_FILE.read_text())
    assert isinstance(data, dict)
    return data


@pytest.fixture(scope="module")
def services(compose: dict[str, Any]) -> dict[str, Any]:
    return compose["services"]


def _argv(value: str | list[str] | None) -> list[str]:
    if value is None:
        return []
    return shlex.split(value) if isinstance(value, str) else [str(v) for v in value]


def affnas_invocations(service: dict[str, Any]) -> list[list[str]]:
    """The `affnas` command lines a service runs, in order, without the leading `affnas`.

    Without an `entrypoint` the image's ENTRYPOINT ["affnas"] gets `command` as arguments;
    an `sh -c SCRIPT` entrypoint (or command) runs the `&&`-joined commands of SCRIPT.
    """
    argv = (_argv(service.get("entrypoint")) or _image_entrypoint()) + _argv(service.get("command"))
    if argv[:2] in (["sh", "-c"], ["/bin/sh", "-c"]):
        assert len(argv) == 3, f"sh -c takes one script: {argv}"
        steps = [shlex.split(part) for part in re.split(r"&&|;", argv[2])]
    else:
        steps = [argv]
    invocations = []
    for step in steps:
        if step[:1] == ["exec"]:
            step = step[1:]
        assert step[:1] == ["affnas"], f"not an affnas command: {shlex.join(step)}"
        invocations.append(step[1:])
    return invocations


def parse_affnas(args: list[str]) -> Any:
    try:
        return build_parser().parse_args(args)
    except SystemExit as exc:
        pytest.fail(f"`affnas {shlex.join(args)}` is not a valid affnas command (exit {exc.code})")


def test_services_exist(services: dict[str, Any]) -> None:
    assert {"postgres", "redis", "api", "worker"} <= set(services)
    assert services["postgres"]["image"].startswith("postgres:16")
    assert services["redis"]["image"].startswith("redis:7")
    for name in AFFNAS_SERVICES:
        assert services[name]["build"] == ".", f"{name} must be built from this repository"


def test_every_affnas_command_is_real(services: dict[str, Any]) -> None:
    for name in AFFNAS_SERVICES:
        for args in affnas_invocations(services[name]):
            parse_affnas(args)


def test_api_migrates_then_serves_on_the_published_port(services: dict[str, Any]) -> None:
    api = services["api"]
    invocations = affnas_invocations(api)
    assert [a[:2] for a in invocations[:1]] == [["db", "upgrade"]], "api must run `affnas db upgrade` first"
    serve = parse_affnas(invocations[-1])
    assert serve.command == "serve"
    assert serve.host == "0.0.0.0", "inside a container the API must listen on every interface"
    assert any(str(p).endswith(f":{serve.port}") for p in api["ports"]), "api publishes the port it serves on"
    assert f":{serve.port}/api/v1/health" in " ".join(_argv(api["healthcheck"]["test"]))


def test_worker_runs_the_queue_worker_and_scales(services: dict[str, Any]) -> None:
    worker = services["worker"]
    [args] = affnas_invocations(worker)
    assert parse_affnas(args).command == "worker"
    assert "container_name" not in worker, "a fixed container name prevents --scale worker=N"
    assert "ports" not in worker, "published host ports prevent --scale worker=N"
    assert worker["environment"]["AFFNAS_TORCH_THREADS"] == "1"
    assert worker["restart"] == "unless-stopped"
    match = re.fullmatch(r"(\d+)([sm])", str(worker["stop_grace_period"]))
    assert match, "stop_grace_period like 90s or 10m"
    assert int(match[1]) * {"s": 1, "m": 60}[match[2]] >= 60, "a worker needs time to finish its epoch"


def test_healthchecks(services: dict[str, Any]) -> None:
    assert "pg_isready" in " ".join(_argv(services["postgres"]["healthcheck"]["test"]))
    assert _argv(services["redis"]["healthcheck"]["test"])[-2:] == ["redis-cli", "ping"]
    api_test = _argv(services["api"]["healthcheck"]["test"])
    assert api_test[:2] == ["CMD", "python"], "python:3.11-slim has no curl or wget; use python"


def test_api_healthcheck_passes_on_200_and_fails_otherwise(services: dict[str, Any]) -> None:
    """Run the healthcheck's python against a stand-in server answering 200, then 503."""
    cmd, python, flag, code = _argv(services["api"]["healthcheck"]["test"])
    assert (cmd, python, flag) == ("CMD", "python", "-c")
    status = {"code": 200}
    seen: list[str] = []

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            seen.append(self.path)
            self.send_response(status["code"])
            self.end_headers()

        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        local = re.sub(r"//(localhost|127\.0\.0\.1):8000/", f"//127.0.0.1:{server.server_port}/", code)
        assert local != code, "the healthcheck must call the API on port 8000"
        run = [sys.executable, "-c", local]
        assert subprocess.run(run, capture_output=True, timeout=30).returncode == 0
        status["code"] = 503
        assert subprocess.run(run, capture_output=True, timeout=30).returncode != 0
    finally:
        server.shutdown()
        server.server_close()
    assert seen == ["/api/v1/health", "/api/v1/health"]


def test_depends_on_waits_for_healthy_services(services: dict[str, Any]) -> None:
    expected = {"api": {"postgres", "redis"}, "worker": {"api", "redis"}}
    for name, needs in expected.items():
        depends_on = services[name]["depends_on"]
        assert isinstance(depends_on, dict), f"{name}: depends_on needs conditions, not a list"
        for dep in needs:
            assert depends_on[dep]["condition"] == "service_healthy", f"{name} must wait for {dep} healthy"
    for name, service in services.items():
        for dep, spec in (service.get("depends_on") or {}).items():
            if isinstance(spec, dict) and spec.get("condition") == "service_healthy":
                assert "healthcheck" in services[dep], f"{name} waits for {dep} healthy, which has no healthcheck"


def _mounts(service: dict[str, Any]) -> dict[str, str]:
    """Named-volume or bind source → container path, for the short `source:target` syntax."""
    mounts = {}
    for entry in service.get("volumes", []):
        source, target = str(entry).split(":")[:2]
        mounts[source] = target
    return mounts


def test_volumes_declared_and_mounted(compose: dict[str, Any], services: dict[str, Any]) -> None:
    declared = set(compose["volumes"])
    assert {"pgdata", "redisdata", "affnas-data"} <= declared
    for name, service in services.items():
        for source in _mounts(service):
            if not source.startswith((".", "/", "~")):
                assert source in declared, f"{name} mounts undeclared volume {source}"
    assert _mounts(services["postgres"])["pgdata"] == "/var/lib/postgresql/data"
    assert _mounts(services["redis"])["redisdata"] == "/data"
    assert _argv(services["redis"]["command"])[-2:] == ["--appendonly", "yes"], "redis must persist the queue"
    for name in AFFNAS_SERVICES:
        data_dir = services[name]["environment"].get("AFFNAS_DATA_DIR", "/data")
        assert _mounts(services[name])["affnas-data"] == data_dir, f"{name}: shared data volume at its data dir"


def test_environment_uses_contract_names_and_compose_services(services: dict[str, Any]) -> None:
    known = {f"AFFNAS_{field.upper()}" for field in Settings.model_fields}
    postgres_env = services["postgres"]["environment"]
    for name in AFFNAS_SERVICES:
        env = services[name]["environment"]
        assert isinstance(env, dict)
        unknown = {key for key in env if key.startswith("AFFNAS_")} - known
        assert not unknown, f"{name}: {unknown} are not settings (CONTRACT §3)"
        url = make_url(env["AFFNAS_DATABASE_URL"])
        assert url.drivername == "postgresql+psycopg"
        assert (url.host, url.port) == ("postgres", 5432)
        assert (url.username, url.password, url.database) == (
            postgres_env["POSTGRES_USER"],
            postgres_env["POSTGRES_PASSWORD"],
            postgres_env["POSTGRES_DB"],
        )
        assert re.fullmatch(r"redis://redis:6379/\d+", env["AFFNAS_REDIS_URL"])


def test_docker_compose_config_accepts_the_file() -> None:
    """Where the compose plugin is installed, let it validate the file (needs no engine)."""
    docker = shutil.which("docker")
    if docker is None or subprocess.run([docker, "compose", "version"], capture_output=True).returncode != 0:
        pytest.skip("the docker compose plugin is not installed")
    result = subprocess.run(
        [docker, "compose", "-f", str(COMPOSE_FILE), "config", "--quiet"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
