"""Robot registry: validate with the core, store immutable revisions, resolve references."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from cdpr import presets
from cdpr.checks import Finding, check_robot
from cdpr.robot import Robot
from service.db.tables import RobotRevision, iso, utc_now
from service.kit.errors import (
    Conflict,
    InvalidInput,
    NotFound,
    invalid_from_value_error,
    problem_entry,
)
from service.kit.pagination import PageParams
from service.kit.security import Principal
from service.robots import repository
from service.robots.report import BOUNDED_SECONDS, GRACE_SECONDS, bounded, physics_report
from service.robots.schemas import RobotCreate

_UUID = re.compile(r"^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$")
_NAME_AT_REVISION = re.compile(r"^(?P<name>[^@]+)@(?P<revision>[1-9][0-9]{0,8})$")


def build_robot(payload: RobotCreate) -> Robot:
    """The core's validated Robot; its ValueError becomes a 422 naming the field."""
    try:
        return Robot.from_dict(payload.model_dump())
    except ValueError as error:
        raise invalid_from_value_error(error) from None


def registration_seconds(deadline: float) -> float:
    """How long each of a registration's two computations (the checks, the report) may take
    within a request of this deadline (s): half of it each, less the 0.25 s grace
    :func:`service.robots.report.bounded` allows past its deadline, so that both stuck end
    within the deadline + 0.5 s."""
    return min(BOUNDED_SECONDS, max(deadline / 2 - GRACE_SECONDS, 0.1))


def check_physics(robot: Robot, *, seconds: float = BOUNDED_SECONDS) -> list[dict[str, Any]]:
    """The core's plausibility checks (``cdpr.checks``): a 422 naming every field that cannot
    be; else the warnings of the answer, each ``{field, code, message}``."""
    finished, found = bounded(lambda: check_robot(robot), seconds=seconds)
    findings = found if finished and found is not None else []
    errors = [f for f in findings if f.severity == "error"]
    if errors:
        entries = [problem_entry(("body", *f.field), f.message, error_type=f.code) for f in errors]
        shown = "; ".join(f"`{entry['field']}`: {entry['message']}" for entry in entries[:3])
        raise InvalidInput(shown, errors=entries)
    warnings = [_warning(f) for f in findings if f.severity == "warning"]
    if not finished:
        warnings.append(
            {
                "field": "",
                "code": "checks_unfinished",
                "message": f"the plausibility checks did not finish within {seconds:g} s "
                "(a solver did not return); the robot is stored unchecked",
            }
        )
    return warnings


def _warning(finding: Finding) -> dict[str, Any]:
    entry = problem_entry(finding.field, finding.message, error_type=finding.code)
    return {"field": entry["field"], "code": finding.code, "message": finding.message}


def preset_robot(preset: str, name: str | None) -> Robot:
    try:
        robot = presets.get(preset)
    except ValueError:
        raise NotFound(f"no preset {preset!r}; known presets: {sorted(presets.PRESETS)}") from None
    return robot if name is None else robot.with_changes(name=name)


def create_revision(
    session: Session,
    principal: Principal,
    robot: Robot,
    *,
    statics: str | None = None,
    seconds: float = BOUNDED_SECONDS,
) -> RobotRevision:
    """Store ``robot`` as the next revision of its name in the caller's team, with its physics
    report (service.robots.report) and its default statics: ``statics`` if the client set it,
    else the report's."""
    config = robot.to_dict()
    report: dict[str, Any] | None
    try:
        # None if it does not finish in time: the default statics is then the exact one.
        report = bounded(lambda: physics_report(robot), seconds=seconds)[1]
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        report = None  # the core reports poses it cannot solve per pose; this is a safeguard
    recommended = "coupled" if report is None else report["recommended_statics"]
    chosen, source = (statics, "client") if statics is not None else (recommended, "report")
    for attempt in range(5):
        repository.lock_team(session, principal.team_id)
        revision = (
            repository.latest_revision_number(session, team_id=principal.team_id, name=robot.name)
            + 1
        )
        try:
            row = repository.add(
                session,
                team_id=principal.team_id,
                name=robot.name,
                revision=revision,
                config=config,
            )
            row.physics_report = report
            row.statics = chosen
            row.statics_source = source
            repository.invalidate(session)  # the name's latest revision changes
            session.commit()
            return row
        except IntegrityError:
            # Only if a writer bypassed the lock took this number: take the next one.
            session.rollback()
            if attempt == 4:
                raise
    raise AssertionError("unreachable")


def to_public(row: RobotRevision, warnings: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    config = dict(row.config)
    config.pop("name", None)
    config.setdefault("floor", None)  # the core describes a floor only when one is set
    out = {
        "id": row.id,
        "revision": row.revision,
        "name": row.name,
        "created_at": iso(row.created_at),
        "archived_at": iso(row.archived_at),
        **config,
        "statics": default_statics(row),
        "statics_source": row.statics_source or "default",
        "physics_report": row.physics_report,
    }
    if warnings:
        out["warnings"] = warnings
    return out


def canonical(reference: str) -> str:
    """``reference`` as :func:`resolve` reads it (an id in lower case): the same robot, the
    same key."""
    return reference.lower() if _UUID.match(reference) else reference


def default_statics(row: RobotRevision) -> str:
    """The statics an `ik` request that leaves it out is solved with (``decoupled`` for the
    revisions made before the physics report existed)."""
    return row.statics or "decoupled"


def resolve(session: Session, principal: Principal, reference: str) -> RobotRevision:
    """``reference`` is an id, a name (its latest revision) or ``name@revision``.

    Another team's robot is reported exactly like a missing one.
    """
    row: RobotRevision | None
    if _UUID.match(reference):
        row = repository.by_id(session, team_id=principal.team_id, robot_id=reference.lower())
    elif match := _NAME_AT_REVISION.match(reference):
        row = repository.by_name(
            session, team_id=principal.team_id, name=match["name"], revision=int(match["revision"])
        )
    else:
        row = repository.by_name(session, team_id=principal.team_id, name=reference)
    if row is None:
        raise NotFound(f"no robot {reference!r}")
    return row


def list_page(
    session: Session,
    principal: Principal,
    *,
    name: str | None,
    page: PageParams,
    archived: bool = False,
) -> dict[str, Any]:
    rows, total = repository.page(
        session, team_id=principal.team_id, name=name, page=page, archived=archived
    )
    return page.answer([to_public(row) for row in rows], total)


def require_active(name: str, archived_at: Any) -> None:
    """409 naming the robot if it is archived: no new work (ik, fk, datasets, trainings, paths)
    on an archived robot."""
    if archived_at is not None:
        when = archived_at if isinstance(archived_at, str) else iso(archived_at)
        raise Conflict(
            f"robot {name!r} is archived (since {when}): it takes no new solves, datasets or "
            "trainings; its models and datasets stay readable"
        )


def archive(session: Session, principal: Principal, reference: str) -> RobotRevision:
    """Archive every revision of the robot ``reference`` names (idempotent); the latest row."""
    row = resolve(session, principal, reference)
    moment = row.archived_at or utc_now()
    repository.archive_name(session, team_id=principal.team_id, name=row.name, when=moment)
    repository.invalidate(session)  # every API process drops its cached resolutions
    session.commit()
    latest = repository.by_name(session, team_id=principal.team_id, name=row.name)
    assert latest is not None
    return latest


def update(
    session: Session,
    principal: Principal,
    name: str,
    changes: dict[str, Any],
    *,
    replace: bool,
    seconds: float = BOUNDED_SECONDS,
) -> tuple[RobotRevision, bool, list[dict[str, Any]]]:
    """PUT (``replace``: ``changes`` is the whole configuration) or PATCH (merged into the
    latest revision's) of the existing robot ``name`` (404 if none): a new revision unless the
    configuration is unchanged.
    Returns the row, whether it is new, and the warnings of the checks."""
    latest = repository.by_name(session, team_id=principal.team_id, name=name)
    if latest is None:
        raise NotFound(f"no robot {name!r} (POST /api/v1/robots registers a new one)")
    config = dict(changes) if replace else _merged(latest.config, changes)
    config["name"] = name
    try:
        payload = RobotCreate.model_validate(config)
        robot = Robot.from_dict(payload.model_dump())
    except ValueError as error:
        raise invalid_from_value_error(error) from None
    warnings = check_physics(robot, seconds=seconds)
    statics = payload.statics
    unchanged = (
        latest.archived_at is None
        and Robot.from_dict(latest.config) == robot
        and (statics is None or statics == latest.statics)
    )
    if unchanged:
        return latest, False, warnings
    row = create_revision(session, principal, robot, statics=statics, seconds=seconds)
    return row, True, warnings


def _merged(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """JSON merge patch (RFC 7386) of ``changes`` into ``base``."""
    out = dict(base)
    for key, value in changes.items():
        if value is None:
            out.pop(key, None)
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


@dataclass(frozen=True)
class LoadedRobot:
    id: str
    team_id: str
    robot: Robot
    archived_at: str | None = None
    statics: str = "decoupled"  # the revision's default statics (default_statics)
