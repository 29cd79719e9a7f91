"""Alembic environment: migrates the database of ``core.settings`` (or the URL handed in).

`core.db.migrate` passes the URL in ``config.attributes["database_url"]``; otherwise
the URL comes from the settings (``AFFNAS_DATABASE_URL`` or the SQLite default).
SQLite gets batch mode (``render_as_batch``), so the same migrations run on both backends, and
migrates with foreign keys unenforced (checked once it is done), as batch mode rebuilds tables.
"""

from __future__ import annotations

from alembic import context
from sqlalchemy import Connection

from core.db.models import Base
from core.db.session import make_engine
from core.settings import get_settings

config = context.config
target_metadata = Base.metadata


def _database_url() -> str:
    url = config.attributes.get("database_url")
    return str(url) if url else get_settings().resolved_database_url


def run_migrations_offline() -> None:
    url = _database_url()
    context.configure(
        url=url,
        target_metadata=target_metadata,
        literal_binds=True,
        render_as_batch=url.startswith("sqlite"),
        dialect_opts={"paramstyle": "named"},
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    engine = make_engine(_database_url())
    try:
        with engine.connect() as connection:
            sqlite = connection.dialect.name == "sqlite"
            if sqlite:
                _without_foreign_keys(connection)
            context.configure(
                connection=connection,
                target_metadata=target_metadata,
                render_as_batch=sqlite,
                compare_type=True,
            )
            with context.begin_transaction():
                context.run_migrations()
            if sqlite:
                _check_foreign_keys(connection)
    finally:
        engine.dispose()


def _without_foreign_keys(connection: Connection) -> None:
    """Stop SQLite enforcing foreign keys on this connection while it migrates.

    Batch mode rebuilds a table (copy, drop, rename). With enforcement on, dropping a
    table other rows reference fails, or fires their ``ON DELETE SET NULL``; SQLite's own
    procedure for altering a table turns it off first. The pragma is a no-op inside a
    transaction, hence the commit before it. The engine is disposed after migrating, so no
    session ever gets this connection.
    """
    connection.commit()
    connection.exec_driver_sql("PRAGMA foreign_keys=OFF")
    connection.commit()


def _check_foreign_keys(connection: Connection) -> None:
    """What enforcement would have refused, after the fact: every reference must still resolve."""
    broken = connection.exec_driver_sql("PRAGMA foreign_key_check").all()
    connection.commit()
    if broken:
        raise RuntimeError(f"the migration left {len(broken)} broken foreign key(s), e.g. {tuple(broken[0])}")


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
