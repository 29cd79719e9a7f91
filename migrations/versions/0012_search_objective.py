"""A search's objective (``threshold`` or ``pareto``); a run may have several final models, one per candidate.

Every existing search ran one run per multiplier with one final model each: it gets
``objective`` ``threshold`` (a server default, as ``strategy`` has), its form checked as
0010 checks the other names. ``final_models`` loses its one-per-run ``UNIQUE (run_id)`` for
``UNIQUE (run_id, candidate_id)``: a pareto run finally trains up to ``final_front`` members
of its front.

A final training's job is now named by the final model's id, not its run's
(``affnas-final-<final model id>-a<attempt>``): the job ids of unfinished final trainings are
rewritten to the new form, so that a job enqueued before the upgrade (named by its run) is
not claimed by the wrong row; the reconciler enqueues the renamed job of a queued one, and
retries a running one whose worker, no longer owning its row, stops.

Downgrading refuses while a pareto search or a run with more than one final model exists
(0011 can hold neither), then names unfinished final trainings' jobs by their run again.

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0012"
down_revision: str | None = "0011"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_OBJECTIVE = "threshold"
UNFINISHED = "status IN ('queued', 'running')"


def _form(column: str, dialect: str) -> str:
    if dialect == "postgresql":
        return f"{column} ~ '^[a-z][a-z0-9_]{{0,15}}$'"
    return f"{column} GLOB '[a-z]*' AND {column} NOT GLOB '*[^a-z0-9_]*' AND length({column}) <= 16"


def _job_ids_by(column: str) -> str:
    """``affnas-final-<column>-a<attempts>`` of every unfinished final training (the attempt its job id names)."""
    return (f"UPDATE final_models SET job_id = 'affnas-final-' || CAST({column} AS VARCHAR(16)) || '-a' || "
            f"CAST(attempts AS VARCHAR(16)) WHERE {UNFINISHED}")


def upgrade() -> None:
    dialect = op.get_bind().dialect.name
    with op.batch_alter_table("searches") as batch:
        batch.add_column(sa.Column("objective", sa.String(16), server_default=OLD_OBJECTIVE, nullable=False))
        batch.create_check_constraint(op.f("ck_searches_objective"), _form("objective", dialect))
    with op.batch_alter_table("final_models") as batch:
        batch.drop_constraint(op.f("uq_final_models_run_id"), type_="unique")
        batch.create_unique_constraint(op.f("uq_final_models_run_id_candidate_id"), ["run_id", "candidate_id"])
    op.execute(_job_ids_by("id"))


def downgrade() -> None:
    bind = op.get_bind()
    pareto = bind.execute(sa.text(f"SELECT count(*) FROM searches WHERE objective <> '{OLD_OBJECTIVE}'")).scalar()
    shared = bind.execute(sa.text("SELECT count(*) FROM (SELECT run_id FROM final_models GROUP BY run_id "
                                  "HAVING count(*) > 1) AS shared")).scalar()
    if pareto or shared:
        raise RuntimeError(f"cannot downgrade below 0012: {pareto} search(es) of an objective other than "
                           f"{OLD_OBJECTIVE!r} and {shared} run(s) with more than one final model exist (0011 holds "
                           "one final model per run of threshold searches); delete them first")
    op.execute(_job_ids_by("run_id"))
    with op.batch_alter_table("final_models") as batch:
        batch.drop_constraint(op.f("uq_final_models_run_id_candidate_id"), type_="unique")
        batch.create_unique_constraint(op.f("uq_final_models_run_id"), ["run_id"])
    with op.batch_alter_table("searches") as batch:
        batch.drop_constraint(op.f("ck_searches_objective"), type_="check")
        batch.drop_column("objective")
