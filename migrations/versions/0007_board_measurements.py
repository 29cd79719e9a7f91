"""Board in the loop: a search may ask for its final models to be measured on a board.

``searches.measure_on_board`` (existing searches: false) and ``board_measurements``, one row
per final model and precision (fp32, int8), written by ``affnas board-agent``.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("searches") as batch:
        batch.add_column(sa.Column("measure_on_board", sa.Boolean(), server_default=sa.false(), nullable=False))
    op.create_table(
        "board_measurements",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("final_model_id", sa.Integer(),
                  sa.ForeignKey("final_models.id", name="fk_board_measurements_final_model_id_final_models",
                                ondelete="CASCADE"), nullable=False),
        sa.Column("search_id", sa.Integer(),
                  sa.ForeignKey("searches.id", name="fk_board_measurements_search_id_searches",
                                ondelete="CASCADE"), nullable=False),
        sa.Column("run_id", sa.Integer(),
                  sa.ForeignKey("runs.id", name="fk_board_measurements_run_id_runs", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("precision", sa.String(8), nullable=False),
        sa.Column("flops", sa.BigInteger(), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("job_id", sa.Text(), nullable=True),
        sa.Column("agent", sa.Text(), nullable=True),
        sa.Column("latency_s", sa.Float(), nullable=True),
        sa.Column("ram_bytes", sa.BigInteger(), nullable=True),
        sa.Column("flash_bytes", sa.BigInteger(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("stderr", sa.Text(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed')",
                           name="ck_board_measurements_status"),
        sa.PrimaryKeyConstraint("id", name="pk_board_measurements"),
        sa.UniqueConstraint("final_model_id", "precision", name="uq_board_measurements_final_model_id_precision"),
    )
    op.create_index("ix_board_measurements_final_model_id", "board_measurements", ["final_model_id"])
    op.create_index("ix_board_measurements_search_id", "board_measurements", ["search_id"])


def downgrade() -> None:
    op.drop_index("ix_board_measurements_search_id", table_name="board_measurements")
    op.drop_index("ix_board_measurements_final_model_id", table_name="board_measurements")
    op.drop_table("board_measurements")
    with op.batch_alter_table("searches") as batch:
        batch.drop_column("measure_on_board")
