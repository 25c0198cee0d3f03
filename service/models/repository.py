"""Queries on registered models, their versions and aliases; every query is scoped to a team."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import ColumnElement, and_, delete, func, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from service.db.tables import Job, ModelAlias, ModelVersion, RegisteredModel, new_id, utc_now
from service.kit.pagination import PageParams, paginate


def model_by_name(
    session: Session, *, team_id: str, name: str, lock: bool = False
) -> RegisteredModel | None:
    """The model ``name`` of the team; ``lock``: hold its row until the transaction ends (a
    row lock on PostgreSQL; a SQLite write transaction already excludes every other writer)."""
    query = select(RegisteredModel).where(
        RegisteredModel.team_id == team_id, RegisteredModel.name == name
    )
    if lock:
        query = query.with_for_update()
    return session.scalars(query).one_or_none()


def lock_or_create_model(
    session: Session, *, team_id: str, name: str, robot_name: str
) -> RegisteredModel:
    """The model row, created if missing, locked for the rest of the transaction.

    ``INSERT … ON CONFLICT DO NOTHING`` then ``SELECT … FOR UPDATE``: concurrent first
    registrations of one name neither fail nor create two rows, and version numbering of one
    model is serialised by the row lock.
    """
    values: dict[str, Any] = {
        "id": new_id(),
        "team_id": team_id,
        "name": name,
        "robot_name": robot_name,
        "description": "",
        "created_at": utc_now(),
    }
    dialect = session.get_bind().dialect.name
    insert = postgresql.insert if dialect == "postgresql" else sqlite.insert
    session.execute(
        insert(RegisteredModel)
        .values(**values)
        .on_conflict_do_nothing(index_elements=["team_id", "name"])
    )
    row = model_by_name(session, team_id=team_id, name=name, lock=True)
    assert row is not None  # inserted above, or by a writer that committed before our lock
    return row


def next_version_number(session: Session, model_id: str) -> int:
    value = session.scalar(
        select(func.max(ModelVersion.version)).where(ModelVersion.model_id == model_id)
    )
    return int(value or 0) + 1


def add_version(session: Session, **fields: Any) -> ModelVersion:
    row = ModelVersion(**fields)
    session.add(row)
    session.flush()
    return row


def version(session: Session, *, model_id: str, number: int) -> ModelVersion | None:
    return session.scalars(
        select(ModelVersion).where(
            ModelVersion.model_id == model_id, ModelVersion.version == number
        )
    ).one_or_none()


def version_by_id(session: Session, version_id: str) -> ModelVersion | None:
    return session.get(ModelVersion, version_id)


def versions(session: Session, *, model_id: str, numbers: Sequence[int]) -> list[ModelVersion]:
    return list(
        session.scalars(
            select(ModelVersion).where(
                ModelVersion.model_id == model_id, ModelVersion.version.in_(list(numbers))
            )
        ).all()
    )


def versions_page(
    session: Session, *, model_id: str, include_archived: bool, page: PageParams
) -> tuple[list[ModelVersion], int]:
    """In version order (as a robot's revisions)."""
    condition: ColumnElement[bool] = ModelVersion.model_id == model_id
    if not include_archived:
        condition = and_(condition, ModelVersion.archived_at.is_(None))
    return paginate(
        session, select(ModelVersion).where(condition).order_by(ModelVersion.version), page
    )


def aliases(session: Session, model_ids: Sequence[str]) -> list[tuple[str, str, int, str]]:
    """(model id, alias, version number, version id) of the models, by alias."""
    if not model_ids:
        return []
    rows = session.execute(
        select(ModelAlias.model_id, ModelAlias.alias, ModelVersion.version, ModelVersion.id)
        .join(ModelVersion, ModelVersion.id == ModelAlias.version_id)
        .where(ModelAlias.model_id.in_(list(model_ids)))
        .order_by(ModelAlias.alias)
    ).all()
    return [(row[0], row[1], int(row[2]), row[3]) for row in rows]


def aliases_of_version(session: Session, version_id: str) -> list[str]:
    return list(
        session.scalars(
            select(ModelAlias.alias)
            .where(ModelAlias.version_id == version_id)
            .order_by(ModelAlias.alias)
        ).all()
    )


def alias(session: Session, *, model_id: str, name: str) -> ModelAlias | None:
    return session.scalars(
        select(ModelAlias).where(ModelAlias.model_id == model_id, ModelAlias.alias == name)
    ).one_or_none()


def set_alias(
    session: Session,
    *,
    model_id: str,
    name: str,
    version_id: str,
    forced: dict[str, Any] | None = None,
) -> str | None:
    """Point ``name`` at ``version_id`` (one row per alias, so the move is one UPDATE), with the
    record of a forced move (None: not forced); the version id it pointed at before, if any.
    Call with the model's row locked."""
    row = alias(session, model_id=model_id, name=name)
    if row is None:
        session.add(
            ModelAlias(
                model_id=model_id,
                alias=name,
                version_id=version_id,
                updated_at=utc_now(),
                forced=forced,
            )
        )
        session.flush()
        return None
    previous = row.version_id
    row.version_id = version_id
    row.updated_at = utc_now()
    row.forced = forced
    session.flush()
    return previous


def forced_aliases(session: Session, model_ids: Sequence[str]) -> dict[str, dict[str, Any]]:
    """model id -> {alias: the record of its last forced move} (aliases set without force are
    left out)."""
    if not model_ids:
        return {}
    rows = session.execute(
        # Filtered here: a JSON column may hold JSON null rather than SQL NULL.
        select(ModelAlias.model_id, ModelAlias.alias, ModelAlias.forced).where(
            ModelAlias.model_id.in_(list(model_ids))
        )
    ).all()
    out: dict[str, dict[str, Any]] = {}
    for model_id, name, forced in rows:
        if forced:
            out.setdefault(str(model_id), {})[str(name)] = forced
    return out


def scoring_job_of(session: Session, training_job_id: str) -> str | None:
    """The ``scoring`` job that waits for a training job, if any."""
    return session.scalar(
        select(Job.id).where(Job.depends_on == training_job_id, Job.kind == "scoring").limit(1)
    )


def version_of_job(session: Session, job_id: str) -> ModelVersion | None:
    """The version the training job ``job_id`` registered, if it did."""
    return session.scalars(select(ModelVersion).where(ModelVersion.job_id == job_id)).one_or_none()


def delete_alias(session: Session, *, model_id: str, name: str) -> bool:
    result = session.execute(
        delete(ModelAlias)
        .where(ModelAlias.model_id == model_id, ModelAlias.alias == name)
        .execution_options(synchronize_session=False)
    )
    return int(getattr(result, "rowcount", 0)) == 1


def models_page(
    session: Session, *, team_id: str, robot_name: str | None, page: PageParams
) -> tuple[list[RegisteredModel], int]:
    condition: ColumnElement[bool] = RegisteredModel.team_id == team_id
    if robot_name is not None:
        condition = and_(condition, RegisteredModel.robot_name == robot_name)
    return paginate(
        session, select(RegisteredModel).where(condition).order_by(RegisteredModel.name), page
    )


def version_counts(session: Session, model_ids: Sequence[str]) -> dict[str, tuple[int, int | None]]:
    """model id -> (number of versions, highest version not archived)."""
    if not model_ids:
        return {}
    live = func.max(ModelVersion.version).filter(ModelVersion.archived_at.is_(None))
    rows = session.execute(
        select(ModelVersion.model_id, func.count(), live)
        .where(ModelVersion.model_id.in_(list(model_ids)))
        .group_by(ModelVersion.model_id)
    ).all()
    return {row[0]: (int(row[1]), None if row[2] is None else int(row[2])) for row in rows}


# -- resolution of surrogate references (one query each) -------------------------------------
_RESOLVED = (
    RegisteredModel.robot_name,
    ModelVersion.id,
    ModelVersion.version,
    ModelVersion.physics,
)
Resolved = tuple[str, str, int, dict[str, Any] | None]


def resolve_alias(session: Session, *, team_id: str, name: str, alias_name: str) -> Resolved | None:
    """(robot name, version id, number, physics) of the live version ``alias_name`` points
    at."""
    row = session.execute(
        select(*_RESOLVED)
        .join(ModelAlias, ModelAlias.model_id == RegisteredModel.id)
        .join(ModelVersion, ModelVersion.id == ModelAlias.version_id)
        .where(
            RegisteredModel.team_id == team_id,
            RegisteredModel.name == name,
            ModelAlias.alias == alias_name,
            ModelVersion.archived_at.is_(None),
        )
    ).first()
    return None if row is None else (row[0], row[1], int(row[2]), row[3])


def resolve_number(
    session: Session, *, team_id: str, name: str, number: int | None
) -> Resolved | None:
    """Version ``number`` (archived or not), or with None the highest version not archived."""
    query = (
        select(*_RESOLVED)
        .join(ModelVersion, ModelVersion.model_id == RegisteredModel.id)
        .where(RegisteredModel.team_id == team_id, RegisteredModel.name == name)
    )
    if number is None:
        query = (
            query.where(ModelVersion.archived_at.is_(None))
            .order_by(ModelVersion.version.desc())
            .limit(1)
        )
    else:
        query = query.where(ModelVersion.version == number)
    row = session.execute(query).first()
    return None if row is None else (row[0], row[1], int(row[2]), row[3])


def parameters(session: Session, version_id: str) -> dict[str, Any] | None:
    value = session.scalar(select(ModelVersion.parameters).where(ModelVersion.id == version_id))
    return None if value is None else dict(value)
