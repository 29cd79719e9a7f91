"""`affnas db …`, `affnas team …` and `affnas dataset …`, run as the real console script."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from fastapi.testclient import TestClient

from core.db.migrate import head_revision
from server.main import create_app

AFFNAS = Path(sys.executable).parent / "affnas"


def affnas(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(AFFNAS), *args], env={**os.environ, **env}, capture_output=True, text=True)


def test_db_upgrade_on_the_default_sqlite_file(tmp_path):
    env = {"AFFNAS_DATA_DIR": str(tmp_path / "data"), "AFFNAS_DATABASE_URL": ""}  # "" means the default
    result = affnas(env, "db", "upgrade")
    assert result.returncode == 0, result.stderr
    assert f"revision {head_revision()}" in result.stdout
    assert (tmp_path / "data" / "affnas.sqlite3").is_file()
    current = affnas(env, "db", "current")
    assert current.stdout.strip() == f"current: {head_revision()}; head: {head_revision()}"


def test_db_upgrade_downgrade_on_postgresql(pg_database_factory):
    env = {"AFFNAS_DATABASE_URL": pg_database_factory("cli")}
    assert affnas(env, "db", "current").stdout.startswith("current: base")
    assert affnas(env, "db", "upgrade").returncode == 0
    assert affnas(env, "db", "current").stdout.startswith(f"current: {head_revision()}")
    down = affnas(env, "db", "downgrade", "base")
    assert down.returncode == 0 and "base" in down.stdout
    bad = affnas(env, "db", "downgrade", "nonsense")
    assert bad.returncode == 2 and "REV" in bad.stderr


def test_team_create_key_works_until_revoked(settings, orchestrator):
    env = {"AFFNAS_DATABASE_URL": settings.resolved_database_url, "AFFNAS_DATA_DIR": str(settings.data_dir)}
    created = affnas(env, "team", "create", "cli-team")
    assert created.returncode == 0, created.stderr
    key = created.stdout.splitlines()[-1]
    assert key.startswith("affnas_") and " " not in key
    duplicate = affnas(env, "team", "create", "cli-team")
    assert duplicate.returncode == 2 and "already exists" in duplicate.stderr

    with TestClient(create_app(settings, orchestrator=orchestrator)) as client:
        headers = {"Authorization": f"Bearer {key}"}
        assert client.get("/api/v1/searches", headers=headers).status_code == 200
        listed = affnas(env, "team", "list")
        assert "cli-team" in listed.stdout and key[:15] in listed.stdout
        revoked = affnas(env, "team", "revoke-key", key[:15])
        assert revoked.returncode == 0, revoked.stderr
        assert client.get("/api/v1/searches", headers=headers).status_code == 401
        again = affnas(env, "team", "revoke-key", key[:15])
        assert again.returncode == 2 and "no live key" in again.stderr
        assert "(revoked)" in affnas(env, "team", "list").stdout


def test_dataset_add_and_list(tmp_path):
    env = {"AFFNAS_DATA_DIR": str(tmp_path / "data")}
    root = tmp_path / "umd"
    root.mkdir()
    added = affnas(env, "dataset", "add", "umd", "--kind", "umd", "--path", str(root), "--options", '{"a": 1}')
    assert added.returncode == 0, added.stderr
    assert json.loads(added.stdout) == {"name": "umd", "kind": "umd", "path": str(root.resolve()), "options": {"a": 1}}
    names = [json.loads(line)["name"] for line in affnas(env, "dataset", "list").stdout.splitlines()]
    assert names == ["synthetic", "umd"]
    bad = affnas(env, "dataset", "add", "x", "--kind", "tarball")
    assert bad.returncode == 2 and "kind" in bad.stderr
    bad = affnas(env, "dataset", "add", "y", "--kind", "umd", "--path", str(root), "--options", "[1]")
    assert bad.returncode == 2 and "--options" in bad.stderr
