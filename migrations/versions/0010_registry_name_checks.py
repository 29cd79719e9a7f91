"""A search's strategy, mutation reach and fidelity are checked for the form of a registered name.

The names themselves are the registries' of ``search_space`` (a strategy registered later
needs no migration); the database checks that each is ``[a-z][a-z0-9_]*`` of at most 16
characters (``core.db.base.NameForm``), as every name recorded so far is.

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-17
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

COLUMNS = ("strategy", "mutation_reach", "fidelity")


def _form(column: str, dialect: str) -> str:
    if dialect == "postgresql":
        return f"{column} ~ '^[a-z][a-z0-9_]{{0,15}}$'"
    return f"{column} GLOB '[a-z]*' AND {column} NOT GLOB '*[^a-z0-9_]*' AND length({column}) <= 16"


def upgrade() -> None:
    dialect = op.get_bind().dialect.name
    with op.batch_alter_table("searches") as batch:
        for column in COLUMNS:
            batch.create_check_constraint(op.f(f"ck_searches_{column}"), _form(column, dialect))


def downgrade() -> None:
    with op.batch_alter_table("searches") as batch:
        for column in COLUMNS:
            batch.drop_constraint(op.f(f"ck_searches_{column}"), type_="check")
