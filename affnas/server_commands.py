"""The server's commands: ``affnas serve``, ``affnas db …``, ``affnas team …``, ``affnas dataset …`` (CONTRACT §3).

Configuration comes from the environment (``AFFNAS_DATABASE_URL``, ``AFFNAS_REDIS_URL``,
``AFFNAS_DATA_DIR``). Heavy imports happen inside the handlers, so that ``affnas describe``
does not load FastAPI or SQLAlchemy.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from affnas.errors import CommandError

if TYPE_CHECKING:
    from core.settings import Settings
    from server.store import Store

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


def add_parser(sub: Any) -> None:
    serve = sub.add_parser("serve", help="serve the HTTP API (uvicorn)")
    serve.add_argument("--host", default=DEFAULT_HOST, help="interface to listen on (default: %(default)s)")
    serve.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (default: %(default)s)")
    serve.add_argument("--processes", type=int, default=1,
                       help="API processes sharing the port (default: %(default)s; each runs the reconciler)")
    serve.set_defaults(handler=run_serve)

    db = sub.add_parser("db", help="database migrations (Alembic)")
    db_sub = db.add_subparsers(dest="db_command", required=True, metavar="ACTION")
    db_sub.add_parser("upgrade", help="apply every migration").set_defaults(handler=run_db_upgrade)
    down = db_sub.add_parser("downgrade", help="revert migrations down to REV (base: empty)")
    down.add_argument("revision", metavar="REV")
    down.set_defaults(handler=run_db_downgrade)
    db_sub.add_parser("current", help="print the database's revision").set_defaults(handler=run_db_current)

    team = sub.add_parser("team", help="teams and their API keys")
    team_sub = team.add_subparsers(dest="team_command", required=True, metavar="ACTION")
    create = team_sub.add_parser("create", help="create a team; prints its API key alone on the last line")
    create.add_argument("name")
    create.set_defaults(handler=run_team_create)
    new_key = team_sub.add_parser("new-key", help="issue another API key to a team")
    new_key.add_argument("name")
    new_key.set_defaults(handler=run_team_new_key)
    revoke = team_sub.add_parser("revoke-key", help="revoke a key, named by its id, its prefix or itself")
    revoke.add_argument("key", metavar="KEY_ID_OR_PREFIX")
    revoke.set_defaults(handler=run_team_revoke_key)
    team_sub.add_parser("list", help="teams and their keys (prefixes only)").set_defaults(handler=run_team_list)

    dataset = sub.add_parser("dataset", help="the dataset catalog")
    ds_sub = dataset.add_subparsers(dest="dataset_command", required=True, metavar="ACTION")
    add = ds_sub.add_parser("add", help="register a dataset directory under a name")
    add.add_argument("name")
    add.add_argument("--kind", required=True, help="synthetic, umd, iit_aff or folder")
    add.add_argument("--path", type=Path, default=None, help="root directory of the dataset's files")
    add.add_argument("--options", default=None, help="JSON object of loader options")
    add.add_argument("--check", action="store_true",
                     help="decode every file as an upload is checked, refuse on problems, record counts and balance")
    add.set_defaults(handler=run_dataset_add)
    ds_sub.add_parser("list", help="every dataset: built-in, public, and each team's uploads (with team_id)"
                      ).set_defaults(handler=run_dataset_list)


def _settings() -> Settings:
    from core.settings import get_settings

    return get_settings()


def _store() -> Store:
    from core.db.session import session_factory_for
    from server.store import Store

    return Store(session_factory_for(_settings()))


def _database_error(exc: Exception) -> CommandError:
    first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return CommandError(f"database: {first_line} (has `affnas db upgrade` run on it?)")


# -- serve ---------------------------------------------------------------------------------
def run_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from affnas.settings_check import checked_settings

    checked_settings()  # a deployment set up with the simulated trainer is refused unless it is a benchmark's
    if not 0 < args.port < 65536:
        raise CommandError(f"--port: {args.port} is not a TCP port")
    if not 1 <= args.processes <= 64:
        raise CommandError(f"--processes: {args.processes} is not between 1 and 64")
    from core.logs import uvicorn_log_config

    uvicorn.run("server.main:create_app", factory=True, host=args.host, port=args.port,
                workers=args.processes if args.processes > 1 else None, log_config=uvicorn_log_config())
    return 0


# -- db ------------------------------------------------------------------------------------
def run_db_upgrade(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import SQLAlchemyError

    from core.db.migrate import current_revision, upgrade

    url = _settings().resolved_database_url
    if url.startswith("sqlite:///"):
        Path(url.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    try:
        upgrade(url)
        print(f"database at revision {current_revision(url)}")
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    return 0


def run_db_downgrade(args: argparse.Namespace) -> int:
    from alembic.util import CommandError as AlembicError
    from sqlalchemy.exc import SQLAlchemyError

    from core.db.migrate import current_revision, downgrade

    url = _settings().resolved_database_url
    try:
        downgrade(url, args.revision)
        print(f"database at revision {current_revision(url) or 'base'}")
    except AlembicError as exc:
        raise CommandError(f"REV: {exc}") from None
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    return 0


def run_db_current(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import SQLAlchemyError

    from core.db.migrate import current_revision, head_revision

    try:
        current = current_revision(_settings().resolved_database_url)
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    print(f"current: {current or 'base (empty)'}; head: {head_revision()}")
    return 0


# -- team ----------------------------------------------------------------------------------
def _check_team_name(name: str) -> None:
    if not name.strip() or len(name) > 100:
        raise CommandError(f"NAME: {name!r} must be 1-100 characters")


def run_team_create(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import SQLAlchemyError

    _check_team_name(args.name)
    try:
        team, key = _store().create_team(args.name)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    print(f"created team {team.name!r} (id {team.id}); its API key (shown once, store it now):")
    print(key)
    return 0


def run_team_new_key(args: argparse.Namespace) -> int:
    try:
        key = _store().issue_key(args.name)
    except LookupError as exc:
        raise CommandError(str(exc)) from None
    print(f"new API key of team {args.name!r} (shown once):")
    print(key)
    return 0


def run_team_revoke_key(args: argparse.Namespace) -> int:
    revoked = _store().revoke_keys(args.key)
    if not revoked:
        raise CommandError(f"KEY_ID_OR_PREFIX: no live key matches {args.key!r} (see `affnas team list`)")
    for key in revoked:
        print(f"revoked key {key.id} ({key.key_prefix}…) of team {key.team!r}")
    return 0


def run_team_list(args: argparse.Namespace) -> int:
    store = _store()
    keys: dict[str, list[str]] = {}
    for key in store.list_keys():
        keys.setdefault(key.team, []).append(f"{key.id}:{key.key_prefix}…{' (revoked)' if key.revoked else ''}")
    for team in store.list_teams():
        print(f"{team.id}\t{team.name}\t{', '.join(keys.get(team.name, [])) or '(no keys)'}")
    return 0


# -- dataset -------------------------------------------------------------------------------
def run_dataset_add(args: argparse.Namespace) -> int:
    from core.datasets.catalog import CatalogError, register_dataset

    options: dict[str, Any] = {}
    if args.options:
        try:
            options = json.loads(args.options)
        except json.JSONDecodeError as exc:
            raise CommandError(f"--options: not JSON ({exc})") from None
        if not isinstance(options, dict):
            raise CommandError("--options: must be a JSON object")
    stats = None
    if args.check:
        stats = _check_dataset_files(args.kind, args.path, options)
    try:
        spec = register_dataset(args.name, args.kind, args.path, _settings().datasets_dir, options, stats)
    except CatalogError as exc:
        raise CommandError(str(exc)) from None
    if spec.kind != "synthetic":
        from core.datasets.snapshot import cached_snapshot

        cached_snapshot(spec, _settings().cache_dir)  # hashed now, not by the first search's request
    out = spec.to_dict()
    if stats is not None:
        out["counts"], out["class_balance"] = stats
    print(json.dumps(out))
    return 0


def _check_dataset_files(kind: str, path: Path | None, options: dict[str, Any]) -> tuple[dict[str, int],
                                                                                          dict[str, float]]:
    from core.datasets.check import DatasetProblems, check_dataset
    from core.datasets.layouts import LAYOUTS

    if kind not in LAYOUTS or path is None:
        raise CommandError(f"--check: needs --path and a kind of files ({', '.join(LAYOUTS)})")
    try:
        result = check_dataset(kind, path.expanduser().resolve(), options=options)
    except DatasetProblems as exc:
        raise CommandError("--check: the dataset is not usable:\n  " + "\n  ".join(exc.problems)) from None
    return result.counts, result.class_balance


def run_dataset_list(args: argparse.Namespace) -> int:
    from core.datasets.catalog import CatalogError, catalog_entries

    try:
        entries = catalog_entries(_settings().datasets_dir, every_team=True)
    except CatalogError as exc:
        raise CommandError(str(exc)) from None
    for entry in entries:
        out = entry.spec.to_dict()
        if entry.team_id is not None:
            out["team_id"] = entry.team_id
        print(json.dumps(out))
    return 0
