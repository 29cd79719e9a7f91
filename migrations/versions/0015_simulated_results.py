"""Simulated results: ``simulated`` on candidates and searches (``AFFNAS_TRAINER=simulated``, benchmarks only).

A candidate's result made up by the simulated trainer is marked ``simulated``, and so is its
search. Every existing row was trained for real: ``false`` (server default).

Revision ID: 0015
Revises: 0014
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0015"
down_revision: str | None = "0014"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ("searches", "candidates")


def upgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("simulated", sa.Boolean(), server_default=sa.false(), nullable=False))


def downgrade() -> None:
    for table in reversed(TABLES):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("simulated")
