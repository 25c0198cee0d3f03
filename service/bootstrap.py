"""What ``cdpr-sag serve`` prepares before the API starts: schema, tokens, the paper robot."""

from __future__ import annotations

from dataclasses import dataclass

from cdpr import compiled, presets
from service.db import migrate
from service.db.engine import Database
from service.keys import service as keys_service
from service.kit.security import Principal
from service.kit.settings import Settings
from service.robots import repository as robots_repository
from service.robots import service as robots_service


@dataclass(frozen=True)
class Prepared:
    generated_token: str | None
    paper_robot_id: str | None


def ensure_preset(db: Database, *, team_name: str, preset: str) -> str:
    """The id of the latest revision named ``preset`` in the team, created if missing."""
    with db.write() as session:
        team = keys_service.ensure_team(session, team_name)
        row = robots_repository.by_name(session, team_id=team.id, name=preset)
        if row is not None:
            return row.id
        principal = Principal.system(team.id, team.name)
        return robots_service.create_revision(session, principal, presets.get(preset)).id


def prepare(settings: Settings, db: Database) -> Prepared:
    """Migrate; in the embedded mode also make the `paper` robot and, if needed, a token."""
    migrate.upgrade(db.engine)
    if settings.bootstrap_token is not None:
        keys_service.ensure_bootstrap_token(db, settings.bootstrap_token.get_secret_value())
    if not settings.is_embedded:
        return Prepared(generated_token=None, paper_robot_id=None)
    # The preset's physics report is solves under a time bound (service.robots.report): the
    # compiled kernels are made ready first, so that a cold cache's compile is not taken for
    # a solve that never ends (the report would be lost, the default coupled).
    compiled.warm()
    robot_id = ensure_preset(db, team_name=keys_service.DEFAULT_TEAM, preset="paper")
    token = None
    if settings.bootstrap_token is None and settings.auth_enabled:
        token = keys_service.rotate_generated_token(db)
    return Prepared(generated_token=token, paper_robot_id=robot_id)
