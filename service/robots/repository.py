"""Queries on robot revisions; every query is scoped to one team."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from service.db.tables import RobotRevision, Team
from service.kit.pagination import PageParams, paginate


def by_id(session: Session, *, team_id: str, robot_id: str) -> RobotRevision | None:
    return session.scalars(
        select(RobotRevision).where(RobotRevision.id == robot_id, RobotRevision.team_id == team_id)
    ).one_or_none()


def by_name(
    session: Session, *, team_id: str, name: str, revision: int | None = None
) -> RobotRevision | None:
    query = select(RobotRevision).where(
        RobotRevision.team_id == team_id, RobotRevision.name == name
    )
    if revision is None:
        query = query.order_by(RobotRevision.revision.desc()).limit(1)
    else:
        query = query.where(RobotRevision.revision == revision)
    return session.scalars(query).first()


def lock_team(session: Session, team_id: str) -> None:
    """Serialise revision numbering within a team (row lock on PostgreSQL; on SQLite the
    IMMEDIATE write transaction already holds the database's write lock)."""
    session.execute(select(Team.id).where(Team.id == team_id).with_for_update())


def latest_revision_number(session: Session, *, team_id: str, name: str) -> int:
    value = session.scalar(
        select(func.max(RobotRevision.revision)).where(
            RobotRevision.team_id == team_id, RobotRevision.name == name
        )
    )
    return int(value or 0)


def add(
    session: Session, *, team_id: str, name: str, revision: int, config: dict[str, Any]
) -> RobotRevision:
    row = RobotRevision(team_id=team_id, name=name, revision=revision, config=config)
    session.add(row)
    session.flush()
    return row


def archive_name(session: Session, *, team_id: str, name: str, when: datetime) -> list[str]:
    """Mark every revision of ``name`` archived at ``when`` (those not archived yet); their ids."""
    ids = list(
        session.scalars(
            select(RobotRevision.id).where(
                RobotRevision.team_id == team_id, RobotRevision.name == name
            )
        )
    )
    session.execute(
        update(RobotRevision)
        .where(
            RobotRevision.team_id == team_id,
            RobotRevision.name == name,
            RobotRevision.archived_at.is_(None),
        )
        .values(archived_at=when)
    )
    return ids


def page(
    session: Session,
    *,
    team_id: str,
    name: str | None,
    page: PageParams,
    archived: bool = False,
) -> tuple[list[RobotRevision], int]:
    """All revisions of ``name``, or else the latest revision of every name; archived robots
    only with ``archived`` (a name's revisions are archived together)."""
    if name is not None:
        condition = (RobotRevision.team_id == team_id) & (RobotRevision.name == name)
        if not archived:
            condition = condition & RobotRevision.archived_at.is_(None)
        query = select(RobotRevision).where(condition).order_by(RobotRevision.revision)
    else:
        latest = (
            select(RobotRevision.name, func.max(RobotRevision.revision).label("revision"))
            .where(RobotRevision.team_id == team_id)
            .group_by(RobotRevision.name)
            .subquery()
        )
        query = (
            select(RobotRevision)
            .join(
                latest,
                (RobotRevision.name == latest.c.name)
                & (RobotRevision.revision == latest.c.revision),
            )
            .where(RobotRevision.team_id == team_id)
            .order_by(RobotRevision.name)
        )
        if not archived:
            query = query.where(RobotRevision.archived_at.is_(None))
    return paginate(session, query, page)
