"""Final models keep their files in the store: weights, ONNX, metrics and overlay, as bytes.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "final_artifacts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("final_model_id", sa.Integer(),
                  sa.ForeignKey("final_models.id", name="fk_final_artifacts_final_model_id_final_models",
                                ondelete="CASCADE"), nullable=False),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("size_bytes", sa.BigInteger(), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("content", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_final_artifacts"),
        sa.UniqueConstraint("final_model_id", "kind", name="uq_final_artifacts_final_model_id_kind"),
    )
    op.create_index("ix_final_artifacts_final_model_id", "final_artifacts", ["final_model_id"])


def downgrade() -> None:
    op.drop_index("ix_final_artifacts_final_model_id", table_name="final_artifacts")
    op.drop_table("final_artifacts")
