"""Queries on teams and API keys."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.db.tables import ApiKey, Team


def team_by_name(session: Session, name: str) -> Team | None:
    return session.scalars(select(Team).where(Team.name == name)).one_or_none()


def add_team(session: Session, name: str) -> Team:
    team = Team(name=name)
    session.add(team)
    session.flush()
    return team


def active_key_by_hash(session: Session, token_hash: str) -> tuple[ApiKey, Team] | None:
    row = session.execute(
        select(ApiKey, Team)
        .join(Team, Team.id == ApiKey.team_id)
        .where(ApiKey.token_hash == token_hash, ApiKey.revoked_at.is_(None))
    ).one_or_none()
    return None if row is None else (row[0], row[1])


def key_by_hash(session: Session, token_hash: str) -> ApiKey | None:
    return session.scalars(select(ApiKey).where(ApiKey.token_hash == token_hash)).one_or_none()


def add_key(
    session: Session,
    *,
    team: Team,
    scope: str,
    token_hash: str,
    label: str,
    bootstrap: str | None = None,
) -> ApiKey:
    key = ApiKey(
        team_id=team.id, scope=scope, token_hash=token_hash, label=label, bootstrap=bootstrap
    )
    session.add(key)
    session.flush()
    return key


def keys_of_team(session: Session, team_id: str) -> Sequence[ApiKey]:
    return session.scalars(
        select(ApiKey).where(ApiKey.team_id == team_id).order_by(ApiKey.created_at, ApiKey.id)
    ).all()


def key_by_id(session: Session, key_id: str) -> ApiKey | None:
    """Any team's key (for the operator's command line, never for a request)."""
    return session.get(ApiKey, key_id)


def key_of_team(session: Session, *, team_id: str, key_id: str) -> ApiKey | None:
    return session.scalars(
        select(ApiKey).where(ApiKey.team_id == team_id, ApiKey.id == key_id)
    ).one_or_none()


def active_keys_with_label(session: Session, *, team_id: str, label: str) -> Sequence[ApiKey]:
    return session.scalars(
        select(ApiKey).where(
            ApiKey.team_id == team_id, ApiKey.label == label, ApiKey.revoked_at.is_(None)
        )
    ).all()


def active_bootstrap_keys(session: Session, *, kind: str) -> Sequence[ApiKey]:
    """The active keys flagged as the ``kind`` bootstrap key (``env`` or ``generated``)."""
    return session.scalars(
        select(ApiKey).where(ApiKey.bootstrap == kind, ApiKey.revoked_at.is_(None))
    ).all()


def revoke(key: ApiKey, when: datetime) -> None:
    key.revoked_at = when
