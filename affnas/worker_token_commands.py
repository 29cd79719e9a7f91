"""``affnas worker-token create|list|revoke``: the credentials workers on other machines fetch datasets with.

A worker given ``AFFNAS_WORKER_TOKEN`` (the token ``create`` prints on its last line) and
``AFFNAS_API_URL`` fetches the datasets it lacks from that API by their snapshot (CONTRACT §6).
A token opens that one route only; a team key is not a worker token. Run on the API's
machine, with its ``AFFNAS_DATABASE_URL``; heavy imports happen inside the handlers.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from affnas.errors import CommandError

if TYPE_CHECKING:
    from server.store import Store

DEFAULT_NAME = "worker"
MAX_NAME_CHARS = 100


def add_parser(sub: Any) -> None:
    tokens = sub.add_parser("worker-token", help="worker tokens: what workers on other machines fetch datasets with")
    tokens_sub = tokens.add_subparsers(dest="worker_token_command", required=True, metavar="ACTION")
    create = tokens_sub.add_parser("create", help="issue a worker token; prints it alone on the last line")
    create.add_argument("--name", default=DEFAULT_NAME,
                        help="what the token is for, e.g. the worker host (default: %(default)s)")
    create.set_defaults(handler=run_create)
    tokens_sub.add_parser("list", help="every worker token (prefixes only)").set_defaults(handler=run_list)
    revoke = tokens_sub.add_parser("revoke", help="revoke a worker token, named by its id, its prefix or itself")
    revoke.add_argument("token", metavar="ID_OR_PREFIX")
    revoke.set_defaults(handler=run_revoke)


def _store() -> Store:
    from core.db.session import session_factory_for
    from core.settings import get_settings
    from server.store import Store

    return Store(session_factory_for(get_settings()))


def _database_error(exc: Exception) -> CommandError:
    first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return CommandError(f"database: {first_line} (has `affnas db upgrade` run on it?)")


def run_create(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import SQLAlchemyError

    name = args.name
    if not name.strip() or len(name) > MAX_NAME_CHARS or not name.isprintable():
        raise CommandError(f"--name: {name!r} must be 1-{MAX_NAME_CHARS} printable characters")
    try:
        info, token = _store().create_worker_token(name)
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    print(f"created worker token {info.id} {info.name!r} ({info.token_prefix}…); give it to workers as "
          "AFFNAS_WORKER_TOKEN, with AFFNAS_API_URL this API's address (shown once, store it now):")
    print(token)
    return 0


def run_list(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import SQLAlchemyError

    try:
        tokens = _store().list_worker_tokens()
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    if not tokens:
        print("(no worker tokens)")
    for token in tokens:
        revoked = f"\trevoked {token.revoked_at:%Y-%m-%d %H:%M}" if token.revoked_at is not None else ""
        print(f"{token.id}\t{token.name}\t{token.token_prefix}…\tcreated {token.created_at:%Y-%m-%d %H:%M}{revoked}")
    return 0


def run_revoke(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import SQLAlchemyError

    try:
        revoked = _store().revoke_worker_tokens(args.token)
    except SQLAlchemyError as exc:
        raise _database_error(exc) from None
    if not revoked:
        raise CommandError(f"ID_OR_PREFIX: no live worker token matches {args.token!r} "
                           "(see `affnas worker-token list`)")
    for token in revoked:
        print(f"revoked worker token {token.id} {token.name!r} ({token.token_prefix}…)")
    return 0
