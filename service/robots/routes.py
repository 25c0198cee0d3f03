"""HTTP routes of the robot registry."""

from __future__ import annotations

import re
from typing import Annotated, Any

from fastapi import APIRouter, Body, Path, Query
from sqlalchemy.orm import Session

from service.db.deps import SessionDep, WriteSessionDep
from service.keys.deps import AuthenticatedRoute, ReadPrincipal, WritePrincipal
from service.kit.deps import SettingsDep
from service.kit.pagination import Page
from service.kit.responses import FastJSONResponse, problem_responses
from service.kit.security import Principal
from service.robots import service
from service.robots.deps import CachedRobotDep
from service.robots.schemas import (
    _ID_SHAPED,
    NAME_PATTERN,
    RobotCreate,
    RobotList,
    RobotName,
    RobotPublic,
    RobotRef,
    RobotReplace,
)

PATCH_DESCRIPTION = (
    "A JSON merge patch of the latest revision (RFC 7386): the fields given replace theirs "
    "(objects are merged, null removes an optional field)"
)
router = APIRouter(prefix="/api/v1/robots", tags=["robots"], route_class=AuthenticatedRoute)


@router.post(
    "",
    status_code=201,
    response_model=RobotPublic,
    responses=problem_responses(400, 401, 403, 413, 422),
)
def create_robot(
    body: RobotCreate, principal: WritePrincipal, session: WriteSessionDep, settings: SettingsDep
) -> FastJSONResponse:
    """Store a configuration; an existing `name` gets its next revision. Its `physics_report`
    (what straight cables and the decoupled statics cost at the effector) decides its default
    `statics` unless the body sets one. The physics checks answer 422 naming the field for
    what cannot be (a cable too heavy to hold its own weight at tau_max, a box outside the
    frame, a load beyond the cables) and list what is merely unusual in `warnings`
    (docs/physics.md, Plausibility checks)."""
    robot = service.build_robot(body)
    seconds = service.registration_seconds(settings.request_deadline_seconds)
    warnings = service.check_physics(robot, seconds=seconds)
    row = service.create_revision(session, principal, robot, statics=body.statics, seconds=seconds)
    return FastJSONResponse(service.to_public(row, warnings), status_code=201)


@router.post(
    "/presets/{preset}",
    status_code=201,
    response_model=RobotPublic,
    responses=problem_responses(401, 403, 404, 422),
)
def create_from_preset(
    preset: Annotated[
        str, Path(max_length=64, description="`paper`, `paper-elastic` or `cogiro` (a platform)")
    ],
    principal: WritePrincipal,
    session: WriteSessionDep,
    settings: SettingsDep,
    name: Annotated[
        RobotName | None, Query(description="Store under this name (default: the preset's)")
    ] = None,
) -> FastJSONResponse:
    """Store a named preset (e.g. the seed paper's robot) as a revision for the caller's team."""
    robot = service.preset_robot(preset, name)
    seconds = service.registration_seconds(settings.request_deadline_seconds)
    warnings = service.check_physics(robot, seconds=seconds)
    row = service.create_revision(session, principal, robot, seconds=seconds)
    return FastJSONResponse(service.to_public(row, warnings), status_code=201)


@router.get("", response_model=RobotList, responses=problem_responses(401, 403, 422))
def list_robots(
    principal: ReadPrincipal,
    session: SessionDep,
    page: Page,
    name: Annotated[
        str | None,
        Query(max_length=64, pattern=NAME_PATTERN, description="All revisions of this name"),
    ] = None,
    archived: Annotated[
        bool, Query(description="Include archived robots (`archived_at` set)")
    ] = False,
) -> FastJSONResponse:
    """The latest revision of every robot of the team, or every revision of `name`; archived
    robots only with `archived=true`."""
    return FastJSONResponse(
        service.list_page(session, principal, name=name, page=page, archived=archived)
    )


@router.get(
    "/{robot_id}", response_model=RobotPublic, responses=problem_responses(401, 403, 404, 422)
)
async def get_robot(robot: CachedRobotDep) -> FastJSONResponse:
    """One revision, by id, by name (latest) or by `name@revision`."""
    # From the process's robot cache (service.robots.cache), as the solve routes.
    return FastJSONResponse(robot.public)


@router.delete(
    "/{robot_id}", response_model=RobotPublic, responses=problem_responses(401, 403, 404, 422)
)
def archive_robot(
    robot_id: RobotRef, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Archive the robot (every revision of its name; idempotent): hidden from lists unless
    `archived=true`, still readable by id or name, and refused (409) for new ik, fk,
    datasets, trainings and paths. Its models and datasets stay listed and downloadable."""
    row = service.archive(session, principal, robot_id)
    return FastJSONResponse(service.to_public(row))


_UNCHANGED: dict[int | str, dict[str, Any]] = {
    200: {"model": RobotPublic, "description": "Unchanged: the latest revision, nothing stored"}
}


def _name_of(session: Session, principal: Principal, reference: str) -> str:
    """The name PUT and PATCH make a revision of: the reference itself if it is a name, else
    the name of the revision an id or `name@revision` addresses (404 if none)."""
    if re.fullmatch(NAME_PATTERN.strip("^$"), reference) and not _ID_SHAPED.match(reference):
        return reference
    return service.resolve(session, principal, reference).name


@router.put(
    "/{robot_id}",
    status_code=201,
    response_model=RobotPublic,
    responses={**_UNCHANGED, **problem_responses(400, 401, 403, 404, 413, 422)},
)
def replace_robot(
    robot_id: RobotRef,
    body: RobotReplace,
    principal: WritePrincipal,
    session: WriteSessionDep,
    settings: SettingsDep,
) -> FastJSONResponse:
    """The whole configuration of the robot `robot_id` names (a name, an id or
    `name@revision`: that revision's name; 404 if none, POST registers new robots): its next
    revision (201), or the latest unchanged (200) when it is the same; `body.name`, if given,
    must be that name."""
    name = _name_of(session, principal, robot_id)
    if body.name is not None and body.name != name:
        raise service.InvalidInput.at(
            ("body", "name"), f"`name` {body.name!r} differs from the path's {name!r}"
        )
    row, created, warnings = service.update(
        session,
        principal,
        name,
        body.model_dump(),
        replace=True,
        seconds=service.registration_seconds(settings.request_deadline_seconds),
    )
    return FastJSONResponse(service.to_public(row, warnings), status_code=201 if created else 200)


@router.patch(
    "/{robot_id}",
    status_code=201,
    response_model=RobotPublic,
    responses={**_UNCHANGED, **problem_responses(400, 401, 403, 404, 413, 422)},
)
def patch_robot(
    robot_id: RobotRef,
    principal: WritePrincipal,
    session: WriteSessionDep,
    settings: SettingsDep,
    body: Annotated[
        dict[str, Any],
        Body(description=PATCH_DESCRIPTION, examples=[{"end_effector_mass": 120}]),
    ],
) -> FastJSONResponse:
    """Merge the fields given into the latest revision of the robot `robot_id` names (JSON
    merge patch): its next revision (201), or the latest unchanged (200)."""
    name = _name_of(session, principal, robot_id)
    if "name" in body and body["name"] != name:
        raise service.InvalidInput.at(("body", "name"), "a patch cannot rename a robot")
    row, created, warnings = service.update(
        session,
        principal,
        name,
        body,
        replace=False,
        seconds=service.registration_seconds(settings.request_deadline_seconds),
    )
    return FastJSONResponse(service.to_public(row, warnings), status_code=201 if created else 200)
