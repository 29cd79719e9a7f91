"""The search's cost options (``predictor``, ``start``, ``warm_start``, ``prune``) and what they record.

Every existing search ran without them: the three flags are ``false`` and ``start`` is
``minimal`` (server defaults, as ``objective`` has), its form checked as 0010 checks the
other names. Candidates gain ``predicted_accuracy`` (what the predictor expected before it
trained), ``proxies`` (zero-cost proxies of the untrained network) and ``prune_reason``; a
run gains ``started_from`` (the candidates a warm start took) and a generation ``predictor``
(what the predictor did when it was proposed). All are NULL on existing rows.

Revision ID: 0013
Revises: 0012
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0013"
down_revision: str | None = "0012"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_START = "minimal"


def _form(column: str, dialect: str) -> str:
    if dialect == "postgresql":
        return f"{column} ~ '^[a-z][a-z0-9_]{{0,15}}$'"
    return f"{column} GLOB '[a-z]*' AND {column} NOT GLOB '*[^a-z0-9_]*' AND length({column}) <= 16"


def upgrade() -> None:
    dialect = op.get_bind().dialect.name
    with op.batch_alter_table("searches") as batch:
        for flag in ("predictor", "warm_start", "prune"):
            batch.add_column(sa.Column(flag, sa.Boolean(), server_default=sa.false(), nullable=False))
        batch.add_column(sa.Column("start", sa.String(16), server_default=OLD_START, nullable=False))
        batch.create_check_constraint(op.f("ck_searches_start"), _form("start", dialect))
    with op.batch_alter_table("runs") as batch:
        batch.add_column(sa.Column("started_from", sa.JSON(), nullable=True))
    with op.batch_alter_table("generations") as batch:
        batch.add_column(sa.Column("predictor", sa.JSON(), nullable=True))
    with op.batch_alter_table("candidates") as batch:
        batch.add_column(sa.Column("predicted_accuracy", sa.Float(), nullable=True))
        batch.add_column(sa.Column("proxies", sa.JSON(), nullable=True))
        batch.add_column(sa.Column("prune_reason", sa.Text(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("candidates") as batch:
        batch.drop_column("prune_reason")
        batch.drop_column("proxies")
        batch.drop_column("predicted_accuracy")
    with op.batch_alter_table("generations") as batch:
        batch.drop_column("predictor")
    with op.batch_alter_table("runs") as batch:
        batch.drop_column("started_from")
    with op.batch_alter_table("searches") as batch:
        batch.drop_constraint(op.f("ck_searches_start"), type_="check")
        batch.drop_column("start")
        for flag in ("prune", "warm_start", "predictor"):
            batch.drop_column(flag)
