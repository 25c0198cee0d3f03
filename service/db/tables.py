"""The ORM tables (SQLAlchemy 2, typed). The schema itself is defined by the Alembic migrations."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

JSONType = JSON().with_variant(JSONB(), "postgresql")


def new_id() -> str:
    return str(uuid.uuid4())


def utc_now() -> datetime:
    return datetime.now(UTC)


def aware(moment: datetime | None) -> datetime | None:
    """``moment`` with its UTC zone (SQLite gives the stored UTC time back without one)."""
    if moment is None:
        return None
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)


def iso(moment: datetime | None) -> str | None:
    """ISO 8601 with the UTC offset, for JSON (None stays None)."""
    value = aware(moment)
    return None if value is None else value.isoformat()


class Base(DeclarativeBase):
    type_annotation_map: ClassVar[dict[Any, Any]] = {datetime: DateTime(timezone=True)}


class Team(Base):
    __tablename__ = "teams"

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class ApiKey(Base):
    """A bearer token; only its SHA-256 is stored (tokens carry 256 random bits)."""

    __tablename__ = "api_keys"

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    team_id: Mapped[str] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"), index=True)
    scope: Mapped[str] = mapped_column(String(16))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    label: Mapped[str] = mapped_column(String(128), default="")
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    revoked_at: Mapped[datetime | None] = mapped_column(default=None)
    # Which bootstrap key this is ("env": CDPR_BOOTSTRAP_TOKEN, "generated": made by serve);
    # None for every key made otherwise. A rotation revokes by this flag, never by the label.
    bootstrap: Mapped[str | None] = mapped_column(String(16), default=None)


class RobotRevision(Base):
    """One immutable configuration; posting the same name again adds revision + 1."""

    __tablename__ = "robots"
    __table_args__ = (
        UniqueConstraint("team_id", "name", "revision", name="uq_robots_team_name_revision"),
        Index("ix_robots_team_name", "team_id", "name"),
    )

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    team_id: Mapped[str] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(64))
    revision: Mapped[int]
    config: Mapped[dict[str, Any]] = mapped_column(JSONType)
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    # Set (on every revision of the name) by DELETE /robots/{robot}: hidden from lists, no
    # new work (migration 0006).
    archived_at: Mapped[datetime | None] = mapped_column(default=None)
    # What each cable model costs at the effector (service.robots.report); None: made before
    # the report existed.
    physics_report: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    # The statics an `ik` request that leaves it out is solved with, and who chose it
    # ("report" or "client"); None: "decoupled" (revisions made before the report existed).
    statics: Mapped[str | None] = mapped_column(String(16), default=None)
    statics_source: Mapped[str | None] = mapped_column(String(16), default=None)


JOB_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
TERMINAL_STATUSES = frozenset({"succeeded", "failed", "cancelled"})


class Job(Base):
    """Long work (dataset generation, training, batch trajectories): the source of truth.

    The queue only carries job ids. A worker claims a job by moving it from ``queued`` to
    ``running`` with a fresh ``lease`` in one conditional UPDATE; every later write of that
    worker (heartbeat, progress, result) is conditional on the lease, so a job whose worker was
    presumed dead and whose lease was handed on can never be finished twice.
    """

    __tablename__ = "jobs"
    __table_args__ = (
        Index("ix_jobs_team_created", "team_id", "created_at"),
        Index("ix_jobs_status_heartbeat", "status", "heartbeat_at"),
        Index("ix_jobs_depends_on", "depends_on"),
        CheckConstraint(
            "status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')",
            name="ck_jobs_status",
        ),
    )

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    team_id: Mapped[str] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(32))
    status: Mapped[str] = mapped_column(String(16), default="queued")
    params: Mapped[dict[str, Any]] = mapped_column(JSONType)
    progress: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    lease: Mapped[str | None] = mapped_column(String(36), default=None)
    worker: Mapped[str | None] = mapped_column(String(128), default=None)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    submitted_by: Mapped[str | None] = mapped_column(String(36), default=None)
    # The compute the job was estimated to need at submission (null: not estimated); the
    # per-team quota on queued work sums it (service/jobs/service.py).
    estimated_seconds: Mapped[float | None] = mapped_column(Float, default=None)
    # A job that waits for another (training for the dataset it is given): claimed only once
    # that one succeeded, failed when it fails or is cancelled (service/jobs/repository.py).
    depends_on: Mapped[str | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL", name="fk_jobs_depends_on"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    enqueued_at: Mapped[datetime | None] = mapped_column(default=None)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    heartbeat_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class JobArtifact(Base):
    """A file a job produced (e.g. a batch of evaluated trajectories as CSV or JSON)."""

    __tablename__ = "job_artifacts"

    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), primary_key=True)
    name: Mapped[str] = mapped_column(String(64), primary_key=True)
    media_type: Mapped[str] = mapped_column(String(64))
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class Dataset(Base):
    """Training data for one robot revision: generated by a job, or uploaded measurements.

    A generated dataset's row exists from submission on; its arrays are written in the same
    transaction that marks its job succeeded, so ``ready_at`` set means complete.
    """

    __tablename__ = "datasets"
    __table_args__ = (Index("ix_datasets_team_created", "team_id", "created_at"),)

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    team_id: Mapped[str] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    robot_id: Mapped[str] = mapped_column(ForeignKey("robots.id", ondelete="RESTRICT"), index=True)
    name: Mapped[str] = mapped_column(String(128), default="")
    source: Mapped[str] = mapped_column(String(16))  # "generated" | "uploaded"
    spec: Mapped[dict[str, Any]] = mapped_column(JSONType)
    n_cables: Mapped[int] = mapped_column(Integer)
    n_train: Mapped[int] = mapped_column(Integer, default=0)
    n_check: Mapped[int] = mapped_column(Integer, default=0)
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    checksum: Mapped[str | None] = mapped_column(String(64), default=None)
    job_id: Mapped[str | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    ready_at: Mapped[datetime | None] = mapped_column(default=None)


class DatasetChunk(Base):
    """Rows ``[start, start + n_rows)`` of one split: float64 little-endian C-order bytes,
    inputs (n_rows x 3) and targets (n_rows x n_cables)."""

    __tablename__ = "dataset_chunks"

    dataset_id: Mapped[str] = mapped_column(
        ForeignKey("datasets.id", ondelete="CASCADE"), primary_key=True
    )
    split: Mapped[str] = mapped_column(String(8), primary_key=True)  # "train" | "check"
    start: Mapped[int] = mapped_column(Integer, primary_key=True)
    n_rows: Mapped[int] = mapped_column(Integer)
    inputs: Mapped[bytes] = mapped_column(LargeBinary)
    targets: Mapped[bytes] = mapped_column(LargeBinary)


class RegisteredModel(Base):
    """A named surrogate of one team for one robot name; its versions are numbered 1, 2, …"""

    __tablename__ = "models"
    __table_args__ = (UniqueConstraint("team_id", "name", name="uq_models_team_name"),)

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    team_id: Mapped[str] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(64))
    robot_name: Mapped[str] = mapped_column(String(64))
    description: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class ModelVersion(Base):
    """One immutable set of trained parameters with its settings, metrics and lineage."""

    __tablename__ = "model_versions"
    __table_args__ = (
        UniqueConstraint("model_id", "version", name="uq_model_versions_model_version"),
        # At most one version per training job (a recovered job cannot register twice).
        Index("ux_model_versions_job_id", "job_id", unique=True),
    )

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=new_id)
    model_id: Mapped[str] = mapped_column(ForeignKey("models.id", ondelete="CASCADE"))
    version: Mapped[int] = mapped_column(Integer)
    source: Mapped[str] = mapped_column(String(16))  # "trained" | "imported"
    robot_id: Mapped[str] = mapped_column(ForeignKey("robots.id", ondelete="RESTRICT"))
    dataset_id: Mapped[str | None] = mapped_column(
        ForeignKey("datasets.id", ondelete="SET NULL"), default=None
    )
    job_id: Mapped[str | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), default=None
    )
    code_version: Mapped[str] = mapped_column(String(64))
    settings: Mapped[dict[str, Any]] = mapped_column(JSONType)
    parameters: Mapped[dict[str, Any]] = mapped_column(JSONType)
    checksum: Mapped[str] = mapped_column(String(64))
    metrics: Mapped[dict[str, Any]] = mapped_column(JSONType)
    history: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    # The physics of the dataset it was fitted or measured on (cable_model, tension_method,
    # statics, sampling, robot_id, robot_revision; null where unknown); None: no dataset.
    physics: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    description: Mapped[str] = mapped_column(Text, default="")
    tags: Mapped[list[str]] = mapped_column(JSONType, default=list)
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    archived_at: Mapped[datetime | None] = mapped_column(default=None)


class ModelAlias(Base):
    """``alias`` of a model points at one of its versions (at most one version per alias)."""

    __tablename__ = "model_aliases"

    model_id: Mapped[str] = mapped_column(
        ForeignKey("models.id", ondelete="CASCADE"), primary_key=True
    )
    alias: Mapped[str] = mapped_column(String(64), primary_key=True)
    version_id: Mapped[str] = mapped_column(ForeignKey("model_versions.id", ondelete="CASCADE"))
    updated_at: Mapped[datetime] = mapped_column(default=utc_now)
    # The last move made with `force` past the gate: {"by", "at", "version", "reasons"}; None:
    # the alias was last set without forcing.
    forced: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
