"""Aliases of a model's versions: pointing one at a version (held by the version's gate and
its physics unless forced, the forced move recorded) and deleting one."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from service.db.tables import ModelVersion, iso, utc_now
from service.kit.errors import Conflict, NotFound, problem_entry
from service.kit.security import Principal
from service.models import repository
from service.models.reading import gate_of, get_model, get_version, physics_key, score_of


def alias_problems(
    name: str, alias: str, row: ModelVersion, before: ModelVersion | None
) -> list[dict[str, Any]]:
    """Why moving ``alias`` from ``before`` to ``row`` needs ``force``: the version is worse
    than straight cables at the effector (its gate), or the move changes the physics every
    client of the alias gets (cable model, tension method or statics)."""
    problems: list[dict[str, Any]] = []
    gate = gate_of(row)
    if gate is not None and gate.get("worse_than_straight"):
        problems.append(
            {
                "type": "worse_than_straight",
                "message": f"version {row.version} of {name!r} is worse than straight cables at "
                f"the end effector: {gate['message']}",
                "gate": gate,
            }
        )
    if before is not None and before.id != row.id:
        old, new = physics_key(before.physics), physics_key(row.physics)
        if old != new:
            problems.append(
                {
                    "type": "physics_change",
                    "message": f"moving {alias!r} from version {before.version} ({old}) to "
                    f"version {row.version} ({new}) changes the physics (cable model/tension "
                    f"method/statics) every client of {name}@{alias} is solved with",
                    "from": before.physics,
                    "to": row.physics,
                }
            )
    return problems


def put_alias(
    session: Session,
    principal: Principal,
    name: str,
    alias: str,
    number: int,
    *,
    force: bool = False,
) -> dict[str, Any]:
    """Point ``alias`` at version ``number`` (created, or moved in one UPDATE). A move the gate
    refuses (:func:`alias_problems`) is 409 naming `force`, unless ``force``: the move is then
    made and recorded with the alias (who, when, why)."""
    model, row = get_version(session, principal, name, number, lock=True)
    if row.archived_at is not None:
        raise Conflict(f"version {number} of {name!r} is archived; an alias cannot point at it")
    existing = repository.alias(session, model_id=model.id, name=alias)
    before = None
    if existing is not None:
        before = repository.version_by_id(session, existing.version_id)
    unchanged = before is not None and before.id == row.id
    # Put again where it points: nothing changes (nor its record of a forced move).
    problems = [] if unchanged else alias_problems(name, alias, row, before)
    if problems and not force:
        raise Conflict(
            " ".join(problem["message"] for problem in problems)
            + '. To move it anyway, send it again with "force": true (the move is recorded).',
            errors=[
                problem_entry(
                    ("body", "force"),
                    problem["message"],
                    error_type=problem["type"],
                    **{
                        key: value
                        for key, value in problem.items()
                        if key not in ("type", "message")
                    },
                )
                for problem in problems
            ],
        )
    forced = None
    if problems:
        forced = {
            "by": principal.key_id,
            "at": iso(utc_now()),
            "version": row.version,
            "reasons": [problem["type"] for problem in problems],
            "message": " ".join(problem["message"] for problem in problems),
        }
    if unchanged and existing is not None:
        forced = existing.forced
    repository.set_alias(session, model_id=model.id, name=alias, version_id=row.id, forced=forced)
    session.commit()
    scored = score_of(row)
    return {
        "name": model.name,
        "alias": alias,
        "version": row.version,
        "previous_version": before.version if before is not None else None,
        "gate": gate_of(row),
        "scored": scored is not None and scored.get("status") == "scored",
        "forced": forced,
    }


def delete_alias(session: Session, principal: Principal, name: str, alias: str) -> None:
    model = get_model(session, principal, name, lock=True)
    if not repository.delete_alias(session, model_id=model.id, name=alias):
        raise NotFound(f"model {name!r} has no alias {alias!r}")
    session.commit()
