"""Alembic environment: migrates the database of ``core.settings`` (or the URL handed in).

`core.db.migrate` passes the URL in ``config.attributes["database_url"]``; otherwise
the URL comes from the settings (``AFFNAS_DATABASE_URL`` or the SQLite default).
SQLite gets batch mode (``render_as_batch``), so the same migrations run on both backends.
"""

from __future__ import annotations

from alembic import context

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
            context.configure(
                connection=connection,
                target_metadata=target_metadata,
                render_as_batch=connection.dialect.name == "sqlite",
                compare_type=True,
            )
            with context.begin_transaction():
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
