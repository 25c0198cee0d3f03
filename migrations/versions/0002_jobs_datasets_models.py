"""Jobs (the source of truth of background work), datasets and the model registry.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

_json = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")
_blob = sa.LargeBinary()


def _when(name: str, nullable: bool = True) -> sa.Column[object]:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def _team() -> sa.Column[object]:
    return sa.Column(
        "team_id", sa.String(36), sa.ForeignKey("teams.id", ondelete="CASCADE"), nullable=False
    )


def upgrade() -> None:
    op.create_table(
        "jobs",
        sa.Column("id", sa.String(36), primary_key=True),
        _team(),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("params", _json, nullable=False),
        sa.Column("progress", _json, nullable=True),
        sa.Column("result", _json, nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("max_attempts", sa.Integer(), nullable=False),
        sa.Column("lease", sa.String(36), nullable=True),
        sa.Column("worker", sa.String(128), nullable=True),
        sa.Column("cancel_requested", sa.Boolean(), nullable=False),
        sa.Column("submitted_by", sa.String(36), nullable=True),
        _when("created_at", nullable=False),
        _when("enqueued_at"),
        _when("started_at"),
        _when("heartbeat_at"),
        _when("finished_at"),
        sa.CheckConstraint(
            "status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')",
            name="ck_jobs_status",
        ),
        sa.CheckConstraint("attempts >= 0 AND max_attempts >= 1", name="ck_jobs_attempts"),
    )
    op.create_index("ix_jobs_team_created", "jobs", ["team_id", "created_at"])
    op.create_index("ix_jobs_status_heartbeat", "jobs", ["status", "heartbeat_at"])
    op.create_table(
        "job_artifacts",
        sa.Column(
            "job_id", sa.String(36), sa.ForeignKey("jobs.id", ondelete="CASCADE"), primary_key=True
        ),
        sa.Column("name", sa.String(64), primary_key=True),
        sa.Column("media_type", sa.String(64), nullable=False),
        sa.Column("data", _blob, nullable=False),
        _when("created_at", nullable=False),
    )
    op.create_table(
        "datasets",
        sa.Column("id", sa.String(36), primary_key=True),
        _team(),
        sa.Column(
            "robot_id",
            sa.String(36),
            sa.ForeignKey("robots.id", ondelete="RESTRICT"),
            nullable=False,
        ),
        sa.Column("name", sa.String(128), nullable=False),
        sa.Column("source", sa.String(16), nullable=False),
        sa.Column("spec", _json, nullable=False),
        sa.Column("n_cables", sa.Integer(), nullable=False),
        sa.Column("n_train", sa.Integer(), nullable=False),
        sa.Column("n_check", sa.Integer(), nullable=False),
        sa.Column("summary", _json, nullable=True),
        sa.Column("checksum", sa.String(64), nullable=True),
        sa.Column(
            "job_id", sa.String(36), sa.ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True
        ),
        _when("created_at", nullable=False),
        _when("ready_at"),
        sa.CheckConstraint("source IN ('generated', 'uploaded')", name="ck_datasets_source"),
    )
    op.create_index("ix_datasets_team_created", "datasets", ["team_id", "created_at"])
    op.create_index("ix_datasets_robot_id", "datasets", ["robot_id"])
    op.create_table(
        "dataset_chunks",
        sa.Column(
            "dataset_id",
            sa.String(36),
            sa.ForeignKey("datasets.id", ondelete="CASCADE"),
            primary_key=True,
        ),
        sa.Column("split", sa.String(8), primary_key=True),
        sa.Column("start", sa.Integer(), primary_key=True),
        sa.Column("n_rows", sa.Integer(), nullable=False),
        sa.Column("inputs", _blob, nullable=False),
        sa.Column("targets", _blob, nullable=False),
        sa.CheckConstraint("split IN ('train', 'check')", name="ck_dataset_chunks_split"),
    )
    op.create_table(
        "models",
        sa.Column("id", sa.String(36), primary_key=True),
        _team(),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("robot_name", sa.String(64), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        _when("created_at", nullable=False),
        sa.UniqueConstraint("team_id", "name", name="uq_models_team_name"),
    )
    op.create_table(
        "model_versions",
        sa.Column("id", sa.String(36), primary_key=True),
        sa.Column(
            "model_id",
            sa.String(36),
            sa.ForeignKey("models.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("source", sa.String(16), nullable=False),
        sa.Column(
            "robot_id",
            sa.String(36),
            sa.ForeignKey("robots.id", ondelete="RESTRICT"),
            nullable=False,
        ),
        sa.Column(
            "dataset_id",
            sa.String(36),
            sa.ForeignKey("datasets.id", ondelete="SET NULL"),
            nullable=True,
        ),
        sa.Column(
            "job_id", sa.String(36), sa.ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True
        ),
        sa.Column("code_version", sa.String(64), nullable=False),
        sa.Column("settings", _json, nullable=False),
        sa.Column("parameters", _json, nullable=False),
        sa.Column("checksum", sa.String(64), nullable=False),
        sa.Column("metrics", _json, nullable=False),
        sa.Column("history", _json, nullable=True),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("tags", _json, nullable=False),
        _when("created_at", nullable=False),
        _when("archived_at"),
        sa.UniqueConstraint("model_id", "version", name="uq_model_versions_model_version"),
        sa.CheckConstraint("version >= 1", name="ck_model_versions_version"),
        sa.CheckConstraint("source IN ('trained', 'imported')", name="ck_model_versions_source"),
    )
    # At most one version per training job: a job recovered after a lost worker cannot
    # register twice (NULLs, i.e. imports, are not constrained).
    op.create_index("ux_model_versions_job_id", "model_versions", ["job_id"], unique=True)
    op.create_table(
        "model_aliases",
        sa.Column(
            "model_id",
            sa.String(36),
            sa.ForeignKey("models.id", ondelete="CASCADE"),
            primary_key=True,
        ),
        sa.Column("alias", sa.String(64), primary_key=True),
        sa.Column(
            "version_id",
            sa.String(36),
            sa.ForeignKey("model_versions.id", ondelete="CASCADE"),
            nullable=False,
        ),
        _when("updated_at", nullable=False),
    )


def downgrade() -> None:
    op.drop_table("model_aliases")
    op.drop_index("ux_model_versions_job_id", table_name="model_versions")
    op.drop_table("model_versions")
    op.drop_table("models")
    op.drop_table("dataset_chunks")
    op.drop_index("ix_datasets_robot_id", table_name="datasets")
    op.drop_index("ix_datasets_team_created", table_name="datasets")
    op.drop_table("datasets")
    op.drop_table("job_artifacts")
    op.drop_index("ix_jobs_status_heartbeat", table_name="jobs")
    op.drop_index("ix_jobs_team_created", table_name="jobs")
    op.drop_table("jobs")
