"""A search's deployment precision and constraints; each candidate's predicted arena and file at that precision.

Existing searches were judged by Flops alone and their memory in float32: they get
``precision`` ``fp32`` and ``constraints`` ``["latency"]``. Existing candidates have no
predicted arena or file size (NULL); their ``fits_device`` stays as it was judged (float32
peak activations and weights). New rows always carry all of them, so the columns have no
server default once the existing rows are filled.

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_PRECISION = "fp32"
OLD_CONSTRAINTS = '["latency"]'


def _form(column: str, dialect: str) -> str:
    if dialect == "postgresql":
        return f"{column} ~ '^[a-z][a-z0-9_]{{0,15}}$'"
    return f"{column} GLOB '[a-z]*' AND {column} NOT GLOB '*[^a-z0-9_]*' AND length({column}) <= 16"


def upgrade() -> None:
    dialect = op.get_bind().dialect.name
    with op.batch_alter_table("searches") as batch:
        batch.add_column(sa.Column("precision", sa.String(16), server_default=OLD_PRECISION, nullable=False))
        batch.add_column(sa.Column("constraints", sa.JSON(), server_default=sa.text(f"'{OLD_CONSTRAINTS}'"),
                                   nullable=False))
    with op.batch_alter_table("searches") as batch:
        batch.alter_column("precision", existing_type=sa.String(16), server_default=None)
        batch.alter_column("constraints", existing_type=sa.JSON(), server_default=None)
        batch.create_check_constraint(op.f("ck_searches_precision"), _form("precision", dialect))
    with op.batch_alter_table("candidates") as batch:
        batch.add_column(sa.Column("predicted_arena_bytes", sa.BigInteger(), nullable=True))
        batch.add_column(sa.Column("predicted_tflite_bytes", sa.BigInteger(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("candidates") as batch:
        batch.drop_column("predicted_tflite_bytes")
        batch.drop_column("predicted_arena_bytes")
    with op.batch_alter_table("searches") as batch:
        batch.drop_constraint(op.f("ck_searches_precision"), type_="check")
        batch.drop_column("constraints")
        batch.drop_column("precision")
