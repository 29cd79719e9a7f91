"""Search strategies: a search's strategy, mutation reach, fidelity and inheritance; each child's parent and budget.

Existing searches are the paper's (1, λ) evolution with ±1-step mutations at full fidelity
(the server defaults); existing candidates keep NULL parents and budgets (not recorded).

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("searches") as batch:
        batch.add_column(sa.Column("strategy", sa.String(16), server_default="evolution", nullable=False))
        batch.add_column(sa.Column("mutation_reach", sa.String(16), server_default="step", nullable=False))
        batch.add_column(sa.Column("fidelity", sa.String(16), server_default="full", nullable=False))
        batch.add_column(sa.Column("inherit", sa.Boolean(), server_default=sa.false(), nullable=False))
        batch.add_column(sa.Column("strategy_params", sa.JSON(), nullable=True))
    with op.batch_alter_table("candidates") as batch:
        batch.add_column(sa.Column("parent_candidate_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("images_trained", sa.BigInteger(), nullable=True))
        batch.create_foreign_key("fk_candidates_parent_candidate_id_candidates", "candidates",
                                 ["parent_candidate_id"], ["id"], ondelete="SET NULL")


def downgrade() -> None:
    with op.batch_alter_table("candidates") as batch:
        batch.drop_constraint("fk_candidates_parent_candidate_id_candidates", type_="foreignkey")
        batch.drop_column("images_trained")
        batch.drop_column("parent_candidate_id")
    with op.batch_alter_table("searches") as batch:
        batch.drop_column("strategy_params")
        batch.drop_column("inherit")
        batch.drop_column("fidelity")
        batch.drop_column("mutation_reach")
        batch.drop_column("strategy")
