"""The SQL store: schema (``models``), engines and sessions, column types, Alembic migrations."""
