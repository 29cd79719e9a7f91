"""Candidates' indexes in the order a page, a search's summary and a huge search's columns read them.

A candidates page sorts the rows its filter matches and keeps ``limit`` of them past ``offset``; with
100,000 candidates in one search (of a million in the store) a page of the succeeded ones, most
accurate first, sorted 66,661 rows (spilling to disk deep in the listing): 143 ms p95. ``GET
/searches/{id}`` counted the search's candidates by run and status, its children done and its budget
in three aggregates over its 100,000 entries of the ``(search_id, status)`` index (0016): 118 ms p95.
The API now reads the summary in one aggregate by run and status (``server.store.searches``), and
these indexes hold the entries in the order each reads them, ties by id as the API breaks them:

- ``(search_id, run_id, status)``, carrying (PostgreSQL ``INCLUDE``) slot, images trained and
  training seconds: the summary's aggregate, an index-only scan grouped as it reads (no hash);
- ``(search_id, status, id)``, in place of 0016's covering ``(search_id, status)``: a page filtered
  by status in the default order, and its count;
- ``(search_id, status, val_acc_mean DESC NULLS LAST, id)`` and ``(search_id, val_acc_mean DESC
  NULLS LAST, id)``: the most accurate first (``sort=-val_accuracy.mean``), filtered by status or not;
- ``(search_id, status, penalty, id)``: filtered by status, in selection order (``sort=penalty``);
- ``(search_id, id)`` carries (PostgreSQL ``INCLUDE``) run, generation, status, predicted latency
  and accuracy: what the sample of a huge search's columns reads (``server.store.columns``: its
  front and generations' bests, 100,000 rows read from the table in their order otherwise).

A page then reads ``offset + limit`` entries and stops. The unfiltered default (``id``) and penalty
orders had theirs already (``(search_id, id)``, ``(search_id, penalty)``); the other sort keys still
sort their matches. SQLite has no ``INCLUDE`` and no ``NULLS`` in an index, and needs no ``NULLS``:
it sorts NULL first ascending and last descending, so ``DESC`` is ``DESC NULLS LAST`` there.

Revision ID: 0017
Revises: 0016
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0017"
down_revision: str | None = "0016"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_STATUS = "ix_candidates_search_id_status"
OLD_INCLUDES = ["id", "run_id", "slot", "penalty", "val_acc_mean", "images_trained", "train_seconds"]
SUMMARY = "ix_candidates_search_id_run_id_status"
SUMMARY_INCLUDES = ["slot", "images_trained", "train_seconds"]
STATUS = "ix_candidates_search_id_status_id"
BY_ID = "ix_candidates_search_id_id"
BY_ID_INCLUDES = ["run_id", "generation", "status", "predicted_latency_s", "val_acc_mean"]
STATUS_ACCURACY = "ix_candidates_search_id_status_accuracy"
ACCURACY = "ix_candidates_search_id_accuracy"
STATUS_PENALTY = "ix_candidates_search_id_status_penalty_id"


def _accuracy_desc() -> sa.TextClause:
    postgresql = op.get_bind().dialect.name == "postgresql"
    return sa.text("val_acc_mean DESC NULLS LAST" if postgresql else "val_acc_mean DESC")


def upgrade() -> None:
    op.drop_index(OLD_STATUS, table_name="candidates")
    op.create_index(SUMMARY, "candidates", ["search_id", "run_id", "status"], postgresql_include=SUMMARY_INCLUDES)
    op.create_index(STATUS, "candidates", ["search_id", "status", "id"])
    op.create_index(STATUS_ACCURACY, "candidates", ["search_id", "status", _accuracy_desc(), "id"])
    op.create_index(ACCURACY, "candidates", ["search_id", _accuracy_desc(), "id"])
    op.create_index(STATUS_PENALTY, "candidates", ["search_id", "status", "penalty", "id"])
    if op.get_bind().dialect.name == "postgresql":
        op.drop_index(BY_ID, table_name="candidates")
        op.create_index(BY_ID, "candidates", ["search_id", "id"], postgresql_include=BY_ID_INCLUDES)


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.drop_index(BY_ID, table_name="candidates")
        op.create_index(BY_ID, "candidates", ["search_id", "id"])
    for name in (STATUS_PENALTY, ACCURACY, STATUS_ACCURACY, STATUS, SUMMARY):
        op.drop_index(name, table_name="candidates")
    op.create_index(OLD_STATUS, "candidates", ["search_id", "status"], postgresql_include=OLD_INCLUDES)
