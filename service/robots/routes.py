"""HTTP routes of the robot registry."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query

from service.db.deps import SessionDep, WriteSessionDep
from service.keys.deps import AuthenticatedRoute, ReadPrincipal, WritePrincipal
from service.kit.pagination import Page
from service.kit.responses import FastJSONResponse, problem_responses
from service.robots import service
from service.robots.schemas import (
    NAME_PATTERN,
    RobotCreate,
    RobotList,
    RobotName,
    RobotPublic,
    RobotRef,
)

router = APIRouter(prefix="/api/v1/robots", tags=["robots"], route_class=AuthenticatedRoute)


@router.post(
    "",
    status_code=201,
    response_model=RobotPublic,
    responses=problem_responses(400, 401, 403, 413, 422),
)
def create_robot(
    body: RobotCreate, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Store a configuration; an existing `name` gets its next revision. Its `physics_report`
    (what straight cables and the decoupled statics cost at the effector) decides its default
    `statics` unless the body sets one."""
    robot = service.build_robot(body)
    row = service.create_revision(session, principal, robot, statics=body.statics)
    return FastJSONResponse(service.to_public(row), status_code=201)


@router.post(
    "/presets/{preset}",
    status_code=201,
    response_model=RobotPublic,
    responses=problem_responses(401, 403, 404, 422),
)
def create_from_preset(
    preset: Annotated[str, Path(max_length=64, description="`paper` or `paper-elastic`")],
    principal: WritePrincipal,
    session: WriteSessionDep,
    name: Annotated[
        RobotName | None, Query(description="Store under this name (default: the preset's)")
    ] = None,
) -> FastJSONResponse:
    """Store a named preset (e.g. the seed paper's robot) as a revision for the caller's team."""
    robot = service.preset_robot(preset, name)
    row = service.create_revision(session, principal, robot)
    return FastJSONResponse(service.to_public(row), status_code=201)


@router.get("", response_model=RobotList, responses=problem_responses(401, 403, 422))
def list_robots(
    principal: ReadPrincipal,
    session: SessionDep,
    page: Page,
    name: Annotated[
        str | None,
        Query(max_length=64, pattern=NAME_PATTERN, description="All revisions of this name"),
    ] = None,
) -> FastJSONResponse:
    """The latest revision of every robot of the team, or every revision of `name`."""
    return FastJSONResponse(service.list_page(session, principal, name=name, page=page))


@router.get(
    "/{robot_id}", response_model=RobotPublic, responses=problem_responses(401, 403, 404, 422)
)
def get_robot(
    robot_id: RobotRef, principal: ReadPrincipal, session: SessionDep
) -> FastJSONResponse:
    """One revision, by id, by name (latest) or by `name@revision`."""
    row = service.resolve(session, principal, robot_id)
    return FastJSONResponse(service.to_public(row))
