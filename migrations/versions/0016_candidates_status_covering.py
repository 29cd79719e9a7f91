"""The candidates' ``(search_id, status)`` index covers what a search's summary and a filtered page read.

``GET /searches/{id}`` counts a search's candidates by run and status, its children done and its
training budget, and a candidates page filtered by status sorts by accuracy or penalty. With the
index on ``(search_id, status)`` alone each of those read every row of the search from the table:
with 100,000 candidates in one search (of a million in the store) the search took 0.7 s, a page
0.3 s. On PostgreSQL the index now also carries (``INCLUDE``) the id, run, slot, penalty, mean
accuracy, images trained and training seconds, so they are answered from the index (the id too: a
page picks its ids first); SQLite has no ``INCLUDE`` and keeps the plain index.

Revision ID: 0016
Revises: 0015
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0016"
down_revision: str | None = "0015"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

NAME = "ix_candidates_search_id_status"
INCLUDES = ["id", "run_id", "slot", "penalty", "val_acc_mean", "images_trained", "train_seconds"]


def upgrade() -> None:
    if op.get_bind().dialect.name != "postgresql":
        return
    op.drop_index(NAME, table_name="candidates")
    op.create_index(NAME, "candidates", ["search_id", "status"], postgresql_include=INCLUDES)


def downgrade() -> None:
    if op.get_bind().dialect.name != "postgresql":
        return
    op.drop_index(NAME, table_name="candidates")
    op.create_index(NAME, "candidates", ["search_id", "status"])
