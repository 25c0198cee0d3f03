"""HTTP route of the workspace: a grid over a stored robot's box, each point solved."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any, TypeVar

from fastapi import APIRouter, Query, Request
from starlette.responses import Response

from cdpr.cancel import StopReason, cancellable
from service.kit.compute import compute_of, estimate_ik_seconds
from service.kit.responses import dumps, problem_responses
from service.robots.deps import RobotDep
from service.workspace import service
from service.workspace.schemas import WorkspaceQuery

T = TypeVar("T")


def stoppable(should_stop: StopReason, work: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``work(*args, **kwargs)`` with the core's long loops checking ``should_stop``."""
    with cancellable(should_stop):
        return work(*args, **kwargs)


router = APIRouter(prefix="/api/v1/robots", tags=["robots"])


@router.get("/{robot_id}/workspace",
            responses={**problem_responses(401, 403, 404, 422, 503, 504),
                       200: {"content": {"application/json": {}, "image/png": {}},
                             "description": "The grid and which points are feasible, or a 3-D "
                                            "plot of the feasible points as PNG"}})
async def robot_workspace(loaded: RobotDep, query: Annotated[WorkspaceQuery, Query()],
                          request: Request) -> Response:
    """The wrench-feasible workspace (seed Fig. 3): an nx × ny × nz grid over the robot's
    `workspace_box`, each point solved; `feasible` is indexed like `points`."""
    # RobotDep asks for a read token.
    shape = service.grid_shape(query)
    methods = query.model_dump(include={"cable_model", "tension_method", "statics"})
    # Admitted, bounded by the deadline and stopped if the client leaves (service.kit.compute).
    pool = compute_of(request)
    cost = estimate_ik_seconds(shape[0] * shape[1] * shape[2], loaded.robot.n_cables,
                               query.cable_model, query.statics)
    if query.format == "png":
        image = await pool.run(lambda stop: stoppable(stop, service.workspace_png, loaded.robot,
                                                      shape, **methods),
                               cost=cost, request=request)
        return Response(image, media_type="image/png")
    grid = await pool.run(lambda stop: stoppable(stop, service.workspace_grid, loaded.robot,
                                                 shape, **methods),
                          cost=cost, request=request)
    return Response(dumps({"robot_id": loaded.id, **grid}), media_type="application/json")
