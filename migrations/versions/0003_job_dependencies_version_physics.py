"""A job may wait for another (`jobs.depends_on`); a model version records the physics of its
dataset (`model_versions.physics`), filled in here for the versions that exist.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16
"""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

_json = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")
METHODS = ("cable_model", "tension_method", "statics", "sampling")


def _physics(
    spec: dict[str, Any], source: str, robot_id: str, robot_revision: int | None
) -> dict[str, Any]:
    """As ``service.datasets.service.physics_of`` at this revision (kept here: a migration
    must not change when the code does)."""
    generated = source == "generated"
    return {
        **{key: (spec.get(key) if generated else None) for key in METHODS},
        "robot_id": robot_id,
        "robot_revision": robot_revision,
    }


def upgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("depends_on", sa.String(36), nullable=True))
        batch.create_foreign_key(
            "fk_jobs_depends_on", "jobs", ["depends_on"], ["id"], ondelete="SET NULL"
        )
        batch.create_index("ix_jobs_depends_on", ["depends_on"])
    with op.batch_alter_table("model_versions") as batch:
        batch.add_column(sa.Column("physics", _json, nullable=True))
    bind = op.get_bind()
    versions = sa.table(
        "model_versions",
        sa.column("id", sa.String),
        sa.column("dataset_id", sa.String),
        sa.column("physics", _json),
    )
    datasets = sa.table(
        "datasets",
        sa.column("id", sa.String),
        sa.column("spec", _json),
        sa.column("source", sa.String),
        sa.column("robot_id", sa.String),
    )
    robots = sa.table("robots", sa.column("id", sa.String), sa.column("revision", sa.Integer))
    rows = bind.execute(
        sa.select(
            versions.c.id,
            datasets.c.spec,
            datasets.c.source,
            datasets.c.robot_id,
            robots.c.revision,
        )
        .join(datasets, datasets.c.id == versions.c.dataset_id)
        .join(robots, robots.c.id == datasets.c.robot_id)
    ).all()
    for version_id, spec, source, robot_id, robot_revision in rows:
        bind.execute(
            sa.update(versions)
            .where(versions.c.id == version_id)
            .values(physics=_physics(dict(spec or {}), source, robot_id, robot_revision))
        )


def downgrade() -> None:
    with op.batch_alter_table("model_versions") as batch:
        batch.drop_column("physics")
    with op.batch_alter_table("jobs") as batch:
        batch.drop_index("ix_jobs_depends_on")
        batch.drop_constraint("fk_jobs_depends_on", type_="foreignkey")
        batch.drop_column("depends_on")
