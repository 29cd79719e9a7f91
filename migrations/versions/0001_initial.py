"""The initial schema: teams, keys, datasets, devices, searches, runs, generations, candidates, final models.

The foreign keys from runs and generations to candidates close a cycle; they are added
after the candidates table (batch mode, so SQLite rebuilds those two empty tables).

Revision ID: 0001
Revises: 
Create Date: 2026-12-12
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0001'
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('datasets',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=64), nullable=False),
    sa.Column('kind', sa.String(length=32), nullable=False),
    sa.Column('path', sa.Text(), nullable=True),
    sa.Column('options', sa.JSON(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_datasets')),
    sa.UniqueConstraint('name', name=op.f('uq_datasets_name'))
    )
    op.create_table('device_profiles',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=64), nullable=False),
    sa.Column('seconds_per_mflop', sa.Float(), nullable=False),
    sa.Column('intercept_s', sa.Float(), nullable=False),
    sa.Column('sram_bytes', sa.BigInteger(), nullable=False),
    sa.Column('flash_bytes', sa.BigInteger(), nullable=False),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_device_profiles')),
    sa.UniqueConstraint('name', name=op.f('uq_device_profiles_name'))
    )
    op.create_table('teams',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=100), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_teams')),
    sa.UniqueConstraint('name', name=op.f('uq_teams_name'))
    )
    op.create_table('api_keys',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('team_id', sa.Integer(), nullable=False),
    sa.Column('key_hash', sa.String(length=64), nullable=False),
    sa.Column('key_prefix', sa.String(length=16), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('revoked_at', sa.DateTime(timezone=True), nullable=True),
    sa.ForeignKeyConstraint(['team_id'], ['teams.id'], name=op.f('fk_api_keys_team_id_teams'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_api_keys')),
    sa.UniqueConstraint('key_hash', name=op.f('uq_api_keys_key_hash'))
    )
    op.create_index(op.f('ix_api_keys_key_prefix'), 'api_keys', ['key_prefix'], unique=False)
    op.create_index(op.f('ix_api_keys_team_id'), 'api_keys', ['team_id'], unique=False)
    op.create_table('searches',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('team_id', sa.Integer(), nullable=False),
    sa.Column('dataset_id', sa.Integer(), nullable=False),
    sa.Column('device_id', sa.Integer(), nullable=False),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('status_reason', sa.Text(), nullable=True),
    sa.Column('base_flops', sa.BigInteger(), nullable=False),
    sa.Column('flops_multipliers', sa.JSON(), nullable=False),
    sa.Column('generations', sa.Integer(), nullable=False),
    sa.Column('children', sa.Integer(), nullable=False),
    sa.Column('epochs', sa.Integer(), nullable=False),
    sa.Column('seed', sa.BigInteger(), nullable=False),
    sa.Column('recipe', sa.JSON(), nullable=False),
    sa.Column('search_space', sa.JSON(), nullable=False),
    sa.Column('request', sa.JSON(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('started_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
    sa.CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')", name=op.f('ck_searches_status')),
    sa.ForeignKeyConstraint(['dataset_id'], ['datasets.id'], name=op.f('fk_searches_dataset_id_datasets')),
    sa.ForeignKeyConstraint(['device_id'], ['device_profiles.id'], name=op.f('fk_searches_device_id_device_profiles')),
    sa.ForeignKeyConstraint(['team_id'], ['teams.id'], name=op.f('fk_searches_team_id_teams')),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_searches'))
    )
    op.create_index(op.f('ix_searches_status'), 'searches', ['status'], unique=False)
    op.create_index(op.f('ix_searches_team_id_created_at'), 'searches', ['team_id', 'created_at'], unique=False)
    op.create_table('runs',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('search_id', sa.Integer(), nullable=False),
    sa.Column('multiplier', sa.Float(), nullable=False),
    sa.Column('flops_threshold', sa.BigInteger(), nullable=False),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('generation', sa.Integer(), nullable=False),
    sa.Column('parent_candidate_id', sa.Integer(), nullable=True),
    sa.Column('best_candidate_id', sa.Integer(), nullable=True),
    sa.Column('error', sa.Text(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('started_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
    sa.CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')", name=op.f('ck_runs_status')),
    sa.ForeignKeyConstraint(['search_id'], ['searches.id'], name=op.f('fk_runs_search_id_searches'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_runs')),
    sa.UniqueConstraint('search_id', 'multiplier', name=op.f('uq_runs_search_id_multiplier'))
    )
    op.create_index(op.f('ix_runs_search_id'), 'runs', ['search_id'], unique=False)
    op.create_table('generations',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('run_id', sa.Integer(), nullable=False),
    sa.Column('index', sa.Integer(), nullable=False),
    sa.Column('parent_candidate_id', sa.Integer(), nullable=True),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('selected_candidate_id', sa.Integer(), nullable=True),
    sa.Column('attempts', sa.Integer(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('closed_at', sa.DateTime(timezone=True), nullable=True),
    sa.CheckConstraint("status IN ('open', 'closed')", name=op.f('ck_generations_status')),
    sa.ForeignKeyConstraint(['run_id'], ['runs.id'], name=op.f('fk_generations_run_id_runs'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_generations')),
    sa.UniqueConstraint('run_id', 'index', name=op.f('uq_generations_run_id_index'))
    )
    op.create_table('candidates',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('search_id', sa.Integer(), nullable=False),
    sa.Column('run_id', sa.Integer(), nullable=False),
    sa.Column('generation_id', sa.Integer(), nullable=False),
    sa.Column('generation', sa.Integer(), nullable=False),
    sa.Column('slot', sa.Integer(), nullable=True),
    sa.Column('genome', sa.JSON(), nullable=False),
    sa.Column('canonical', sa.Text(), nullable=False),
    sa.Column('hash', sa.String(length=16), nullable=False),
    sa.Column('mutation', sa.Text(), nullable=True),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('flops', sa.BigInteger(), nullable=False),
    sa.Column('params', sa.Integer(), nullable=False),
    sa.Column('predicted_latency_s', sa.Float(), nullable=False),
    sa.Column('flash_bytes', sa.BigInteger(), nullable=False),
    sa.Column('peak_ram_bytes', sa.BigInteger(), nullable=False),
    sa.Column('fits_device', sa.Boolean(), nullable=False),
    sa.Column('rejection_reason', sa.Text(), nullable=True),
    sa.Column('cache_key', sa.String(length=64), nullable=True),
    sa.Column('cached_from_id', sa.Integer(), nullable=True),
    sa.Column('val_acc_background', sa.Float(), nullable=True),
    sa.Column('val_acc_grasp', sa.Float(), nullable=True),
    sa.Column('val_acc_dont_grasp', sa.Float(), nullable=True),
    sa.Column('val_acc_mean', sa.Float(), nullable=True),
    sa.Column('val_miou', sa.Float(), nullable=True),
    sa.Column('val_loss', sa.Float(), nullable=True),
    sa.Column('penalty', sa.Float(), nullable=True),
    sa.Column('epochs_run', sa.Integer(), nullable=True),
    sa.Column('train_seconds', sa.Float(), nullable=True),
    sa.Column('worker', sa.Text(), nullable=True),
    sa.Column('job_id', sa.Text(), nullable=True),
    sa.Column('attempts', sa.Integer(), nullable=False),
    sa.Column('progress_epoch', sa.Integer(), nullable=True),
    sa.Column('progress_loss', sa.Float(), nullable=True),
    sa.Column('heartbeat_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('error', sa.Text(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('started_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
    sa.CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed', 'rejected', 'cached')", name=op.f('ck_candidates_status')),
    sa.ForeignKeyConstraint(['cached_from_id'], ['candidates.id'], name=op.f('fk_candidates_cached_from_id_candidates'), ondelete='SET NULL'),
    sa.ForeignKeyConstraint(['generation_id'], ['generations.id'], name=op.f('fk_candidates_generation_id_generations'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['run_id'], ['runs.id'], name=op.f('fk_candidates_run_id_runs'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['search_id'], ['searches.id'], name=op.f('fk_candidates_search_id_searches'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_candidates')),
    sa.UniqueConstraint('generation_id', 'slot', name=op.f('uq_candidates_generation_id_slot'))
    )
    op.create_index(op.f('ix_candidates_cache_key_status'), 'candidates', ['cache_key', 'status'], unique=False)
    op.create_index(op.f('ix_candidates_run_id_status'), 'candidates', ['run_id', 'status'], unique=False)
    op.create_index(op.f('ix_candidates_search_id_flops'), 'candidates', ['search_id', 'flops'], unique=False)
    op.create_index(op.f('ix_candidates_search_id_id'), 'candidates', ['search_id', 'id'], unique=False)
    op.create_index(op.f('ix_candidates_search_id_penalty'), 'candidates', ['search_id', 'penalty'], unique=False)
    op.create_index(op.f('ix_candidates_search_id_run_id_generation'), 'candidates', ['search_id', 'run_id', 'generation'], unique=False)
    op.create_index(op.f('ix_candidates_search_id_status'), 'candidates', ['search_id', 'status'], unique=False)
    op.create_table('final_models',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('run_id', sa.Integer(), nullable=False),
    sa.Column('candidate_id', sa.Integer(), nullable=False),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('job_id', sa.Text(), nullable=True),
    sa.Column('attempts', sa.Integer(), nullable=False),
    sa.Column('metrics', sa.JSON(), nullable=True),
    sa.Column('weights_path', sa.Text(), nullable=True),
    sa.Column('onnx_path', sa.Text(), nullable=True),
    sa.Column('metrics_path', sa.Text(), nullable=True),
    sa.Column('overlay_path', sa.Text(), nullable=True),
    sa.Column('error', sa.Text(), nullable=True),
    sa.Column('worker', sa.Text(), nullable=True),
    sa.Column('progress_epoch', sa.Integer(), nullable=True),
    sa.Column('progress_loss', sa.Float(), nullable=True),
    sa.Column('heartbeat_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('started_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
    sa.CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')", name=op.f('ck_final_models_status')),
    sa.ForeignKeyConstraint(['candidate_id'], ['candidates.id'], name=op.f('fk_final_models_candidate_id_candidates')),
    sa.ForeignKeyConstraint(['run_id'], ['runs.id'], name=op.f('fk_final_models_run_id_runs'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_final_models')),
    sa.UniqueConstraint('run_id', name=op.f('uq_final_models_run_id'))
    )

    with op.batch_alter_table("runs") as batch:
        batch.create_foreign_key(
            op.f("fk_runs_parent_candidate_id_candidates"), "candidates", ["parent_candidate_id"], ["id"],
            ondelete="SET NULL",
        )
        batch.create_foreign_key(
            op.f("fk_runs_best_candidate_id_candidates"), "candidates", ["best_candidate_id"], ["id"],
            ondelete="SET NULL",
        )
    with op.batch_alter_table("generations") as batch:
        batch.create_foreign_key(
            op.f("fk_generations_parent_candidate_id_candidates"), "candidates", ["parent_candidate_id"], ["id"],
            ondelete="SET NULL",
        )
        batch.create_foreign_key(
            op.f("fk_generations_selected_candidate_id_candidates"), "candidates", ["selected_candidate_id"],
            ["id"], ondelete="SET NULL",
        )


def downgrade() -> None:
    with op.batch_alter_table("generations") as batch:
        batch.drop_constraint(op.f("fk_generations_selected_candidate_id_candidates"), type_="foreignkey")
        batch.drop_constraint(op.f("fk_generations_parent_candidate_id_candidates"), type_="foreignkey")
    with op.batch_alter_table("runs") as batch:
        batch.drop_constraint(op.f("fk_runs_best_candidate_id_candidates"), type_="foreignkey")
        batch.drop_constraint(op.f("fk_runs_parent_candidate_id_candidates"), type_="foreignkey")
    op.drop_table('final_models')
    op.drop_index(op.f('ix_candidates_search_id_status'), table_name='candidates')
    op.drop_index(op.f('ix_candidates_search_id_run_id_generation'), table_name='candidates')
    op.drop_index(op.f('ix_candidates_search_id_penalty'), table_name='candidates')
    op.drop_index(op.f('ix_candidates_search_id_id'), table_name='candidates')
    op.drop_index(op.f('ix_candidates_search_id_flops'), table_name='candidates')
    op.drop_index(op.f('ix_candidates_run_id_status'), table_name='candidates')
    op.drop_index(op.f('ix_candidates_cache_key_status'), table_name='candidates')
    op.drop_table('candidates')
    op.drop_table('generations')
    op.drop_index(op.f('ix_runs_search_id'), table_name='runs')
    op.drop_table('runs')
    op.drop_index(op.f('ix_searches_team_id_created_at'), table_name='searches')
    op.drop_index(op.f('ix_searches_status'), table_name='searches')
    op.drop_table('searches')
    op.drop_index(op.f('ix_api_keys_team_id'), table_name='api_keys')
    op.drop_index(op.f('ix_api_keys_key_prefix'), table_name='api_keys')
    op.drop_table('api_keys')
    op.drop_table('teams')
    op.drop_table('device_profiles')
    op.drop_table('datasets')
