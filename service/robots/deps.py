"""The robot a route addresses (its ``{robot_id}`` path segment), as a typed dependency."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.db.deps import database_of
from service.keys.deps import ReadPrincipal
from service.kit.security import Principal
from service.kit.state import StateKey
from service.robots.cache import CachedRobot, RobotCache, lookup
from service.robots.schemas import RobotRef
from service.robots.service import LoadedRobot, require_active

ROBOT_CACHE: StateKey[RobotCache] = StateKey("robot cache")


def robot_cache_of(request: Request) -> RobotCache:
    return ROBOT_CACHE.of(request.app)


async def lookup_robot(request: Request, principal: Principal, reference: str) -> CachedRobot:
    """The caller's robot revision and its public body (from the app's cache, else the
    database); 404 if the team has none of that reference."""
    return await lookup(database_of(request), robot_cache_of(request), principal, reference)


async def load_robot(request: Request, principal: Principal, reference: str) -> LoadedRobot:
    """The caller's robot revision (from the app's cache, else the database); 404 if the
    team has none of that reference, 409 if it is archived (every user of this takes new
    work: solves, datasets, paths)."""
    loaded = (await lookup_robot(request, principal, reference)).loaded
    require_active(loaded.robot.name, loaded.archived_at)
    return loaded


async def get_robot(robot_id: RobotRef, principal: ReadPrincipal, request: Request) -> LoadedRobot:
    # Every scope can read a robot: this depends on the read principal, which a read route
    # shares instead of resolving it twice.
    return await load_robot(request, principal, robot_id)


async def get_cached_robot(
    robot_id: RobotRef, principal: ReadPrincipal, request: Request
) -> CachedRobot:
    return await lookup_robot(request, principal, robot_id)


RobotDep = Annotated[LoadedRobot, Depends(get_robot)]
CachedRobotDep = Annotated[CachedRobot, Depends(get_cached_robot)]
"""The robot revision of ``{robot_id}`` with its public body (``GET /robots/{robot_id}``)."""
