"""Device profiles per team, calibrations kept; candidates record the profile and threshold that judged them.

- ``device_profiles``: ``team_id`` (NULL for the built-in snapshots, which every row so far
  is), the fit of a calibrated profile (``r_squared``, ``max_abs_error_s``, ``measurements``);
  names unique per team (``uq_device_profiles_team_id_name``) and once among the built-ins
  (a partial unique index: NULLs are distinct in a unique constraint) instead of unique overall.
- ``candidates``: ``device_profile_id`` and ``flops_threshold``, filled for the rows already
  there from their search's device and their run's threshold (what judged them then too).

Downgrading refuses while team profiles exist: revision 0003 has no place for them.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_BUILTIN_NAME = "uq_device_profiles_builtin_name"
_BUILTIN_ONLY = sa.text("team_id IS NULL")


def upgrade() -> None:
    with op.batch_alter_table("device_profiles") as batch:
        batch.add_column(sa.Column("team_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("r_squared", sa.Float(), nullable=True))
        batch.add_column(sa.Column("max_abs_error_s", sa.Float(), nullable=True))
        batch.add_column(sa.Column("measurements", sa.JSON(), nullable=True))
        batch.drop_constraint("uq_device_profiles_name", type_="unique")
        batch.create_unique_constraint("uq_device_profiles_team_id_name", ["team_id", "name"])
        batch.create_foreign_key("fk_device_profiles_team_id_teams", "teams", ["team_id"], ["id"])
    op.create_index(_BUILTIN_NAME, "device_profiles", ["name"], unique=True,
                    postgresql_where=_BUILTIN_ONLY, sqlite_where=_BUILTIN_ONLY)
    with op.batch_alter_table("candidates") as batch:
        batch.add_column(sa.Column("device_profile_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("flops_threshold", sa.BigInteger(), nullable=True))
        batch.create_foreign_key("fk_candidates_device_profile_id_device_profiles", "device_profiles",
                                 ["device_profile_id"], ["id"])
    op.execute(
        "UPDATE candidates SET "
        "device_profile_id = (SELECT searches.device_id FROM searches WHERE searches.id = candidates.search_id), "
        "flops_threshold = (SELECT runs.flops_threshold FROM runs WHERE runs.id = candidates.run_id)"
    )


def downgrade() -> None:
    teams = op.get_bind().execute(sa.text("SELECT COUNT(*) FROM device_profiles WHERE team_id IS NOT NULL")).scalar()
    if teams:
        raise RuntimeError(f"device_profiles holds {teams} team profile(s), which revision 0003 cannot hold "
                           "(profile names were unique over all teams); not downgrading")
    with op.batch_alter_table("candidates") as batch:
        batch.drop_constraint("fk_candidates_device_profile_id_device_profiles", type_="foreignkey")
        batch.drop_column("flops_threshold")
        batch.drop_column("device_profile_id")
    op.drop_index(_BUILTIN_NAME, table_name="device_profiles",
                  postgresql_where=_BUILTIN_ONLY, sqlite_where=_BUILTIN_ONLY)
    with op.batch_alter_table("device_profiles") as batch:
        batch.drop_constraint("fk_device_profiles_team_id_teams", type_="foreignkey")
        batch.drop_constraint("uq_device_profiles_team_id_name", type_="unique")
        batch.create_unique_constraint("uq_device_profiles_name", ["name"])
        batch.drop_column("measurements")
        batch.drop_column("max_abs_error_s")
        batch.drop_column("r_squared")
        batch.drop_column("team_id")
