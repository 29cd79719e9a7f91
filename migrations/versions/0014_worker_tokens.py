"""Worker tokens: the credential a worker on another machine fetches datasets with (``affnas worker-token``).

``worker_tokens`` holds one row per token, only its sha256 and a prefix to name it (as
``api_keys`` does for team keys); it belongs to no team. Nothing else changes.

Revision ID: 0014
Revises: 0013
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0014"
down_revision: str | None = "0013"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "worker_tokens",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("token_hash", sa.String(64), nullable=False),
        sa.Column("token_prefix", sa.String(32), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_worker_tokens"),
        sa.UniqueConstraint("token_hash", name="uq_worker_tokens_token_hash"),
    )
    op.create_index("ix_worker_tokens_token_prefix", "worker_tokens", ["token_prefix"])


def downgrade() -> None:
    op.drop_index("ix_worker_tokens_token_prefix", table_name="worker_tokens")
    op.drop_table("worker_tokens")
