"""A robot revision's physics report and default statics (`robots.physics_report`,
`robots.statics`, `robots.statics_source`); the record of an alias moved past the gate with
`force` (`model_aliases.forced`). Versions' positioning errors live in their `metrics` (JSON).

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-24
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

_json = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    with op.batch_alter_table("robots") as batch:
        batch.add_column(sa.Column("physics_report", _json, nullable=True))
        batch.add_column(sa.Column("statics", sa.String(16), nullable=True))
        batch.add_column(sa.Column("statics_source", sa.String(16), nullable=True))
    with op.batch_alter_table("model_aliases") as batch:
        batch.add_column(sa.Column("forced", _json, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("model_aliases") as batch:
        batch.drop_column("forced")
    with op.batch_alter_table("robots") as batch:
        batch.drop_column("statics_source")
        batch.drop_column("statics")
        batch.drop_column("physics_report")
