"""Successive halving and weight inheritance: each child's rung and checkpoint, what it inherited.

Existing candidates were trained at full fidelity (``fully_trained`` true, no rung) from
fresh weights; existing generations are at rung 0.

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("generations") as batch:
        batch.add_column(sa.Column("rung", sa.Integer(), server_default=sa.text("0"), nullable=False))
    with op.batch_alter_table("candidates") as batch:
        batch.add_column(sa.Column("rung", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("epochs_target", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("fully_trained", sa.Boolean(), server_default=sa.true(), nullable=False))
        batch.add_column(sa.Column("inherited", sa.JSON(), nullable=True))
    op.create_table(
        "candidate_checkpoints",
        sa.Column("candidate_id", sa.Integer(), nullable=False),
        sa.Column("epochs", sa.Integer(), nullable=False),
        sa.Column("size_bytes", sa.BigInteger(), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("content", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["candidate_id"], ["candidates.id"], ondelete="CASCADE",
                                name="fk_candidate_checkpoints_candidate_id_candidates"),
        sa.PrimaryKeyConstraint("candidate_id", name="pk_candidate_checkpoints"),
    )


def downgrade() -> None:
    op.drop_table("candidate_checkpoints")
    with op.batch_alter_table("candidates") as batch:
        batch.drop_column("inherited")
        batch.drop_column("fully_trained")
        batch.drop_column("epochs_target")
        batch.drop_column("rung")
    with op.batch_alter_table("generations") as batch:
        batch.drop_column("rung")
