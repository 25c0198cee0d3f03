"""HTTP route of the workspace: a grid over a stored robot's box, each point solved."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from starlette.responses import Response

from cdpr.cancel import call_cancellable
from cdpr.costs import estimate_fk_seconds, estimate_ik_seconds
from cdpr.types import FloatArray
from service.keys.deps import ReadPrincipal
from service.kit.compute import ComputePool, compute_of
from service.kit.errors import InvalidInput
from service.kit.responses import dumps, problem_responses
from service.kit.security import Principal
from service.models.deps import SurrogateDep
from service.models.surrogates import Surrogate, Surrogates
from service.robots.defaults import with_default_statics
from service.robots.deps import RobotDep
from service.robots.service import LoadedRobot
from service.workspace import service
from service.workspace.schemas import WorkspaceQuery

router = APIRouter(prefix="/api/v1/robots", tags=["robots"])


@router.get(
    "/{robot_id}/workspace",
    responses={
        **problem_responses(401, 403, 404, 409, 422, 503, 504),
        200: {
            "content": {"application/json": {}, "image/png": {}},
            "description": "The grid and which points are feasible, or a 3-D "
            "plot of the feasible points as PNG; with "
            "`quantity=position_error`, the error at each "
            "point, or a slice's heatmap in mm as PNG",
        },
    },
)
async def robot_workspace(
    loaded: RobotDep,
    principal: ReadPrincipal,
    surrogates: SurrogateDep,
    query: Annotated[WorkspaceQuery, Query()],
    request: Request,
) -> Response:
    """The wrench-feasible workspace (seed Fig. 3): an nx × ny × nz grid over the robot's
    `workspace_box`, each point solved; `feasible` is indexed like `points`. With
    `quantity=position_error`: the positioning error of `model` at each feasible point
    (`position_error`, m, indexed like `points`, null outside; `summary`: max and RMSE), or
    as PNG a horizontal slice at `z` in mm. `statics` left out is the robot revision's
    default statics (its physics report's); the answer says which. A platform robot is held
    at `orientation` (roll, pitch, yaw, rad; default zero) at every point, and its
    positioning map has `orientation_error` (rad) apart from `position_error` (m)."""
    # RobotDep asks for a read token. `statics` left out: the robot revision's default (the
    # answer's `statics` says which).
    query = with_default_statics(query, loaded)
    shape = service.grid_shape(query)
    orientation = service.orientation_of(loaded.robot, query.orientation)
    # Admitted, bounded by the deadline and stopped if the client leaves (service.kit.compute).
    pool = compute_of(request)
    if query.quantity == "position_error":
        return await _position_error(
            loaded, principal, surrogates, query, shape, orientation, pool, request
        )
    methods = query.model_dump(include={"cable_model", "tension_method", "statics"})
    cost = estimate_ik_seconds(
        shape[0] * shape[1] * shape[2], loaded.robot.n_cables, query.cable_model, query.statics
    )
    if query.format == "png":
        image = await pool.run(
            lambda stop: call_cancellable(
                stop,
                service.workspace_png,
                loaded.robot,
                shape,
                orientation=orientation,
                **methods,
            ),
            cost=cost,
            request=request,
        )
        return Response(image, media_type="image/png")
    grid = await pool.run(
        lambda stop: call_cancellable(
            stop,
            service.workspace_grid,
            loaded.robot,
            shape,
            orientation=orientation,
            **methods,
        ),
        cost=cost,
        request=request,
    )
    return Response(dumps({"robot_id": loaded.id, **grid}), media_type="application/json")


async def _position_error(
    loaded: LoadedRobot,
    principal: Principal,
    surrogates: Surrogates,
    query: WorkspaceQuery,
    shape: tuple[int, int, int],
    orientation: FloatArray | None,
    pool: ComputePool,
    request: Request,
) -> Response:
    surrogate: Surrogate | None = None
    if query.model == "surrogate":
        if query.surrogate is None:
            raise InvalidInput.at(
                ("query", "surrogate"),
                "`model=surrogate` needs the `surrogate` whose lengths to follow",
            )
        surrogate = await surrogates.for_request(principal, query.surrogate, loaded.robot)
    methods = query.model_dump(include={"tension_method", "statics"})
    # The exact IK of every point, the model's lengths (a second IK), then forward kinematics
    # of the sagging cables.
    points, m = shape[0] * shape[1] * shape[2], loaded.robot.n_cables
    cost = 2.0 * estimate_ik_seconds(points, m, "catenary", query.statics) + estimate_fk_seconds(
        points, m
    )
    if query.format == "png":
        image = await pool.run(
            lambda stop: call_cancellable(
                stop,
                service.position_error_png,
                loaded.robot,
                shape,
                query.model,
                surrogate=surrogate,
                z=query.z,
                orientation=orientation,
                **methods,
            ),
            cost=cost,
            request=request,
        )
        return Response(image, media_type="image/png")
    grid = await pool.run(
        lambda stop: call_cancellable(
            stop,
            service.position_error_grid,
            loaded.robot,
            shape,
            query.model,
            surrogate=surrogate,
            orientation=orientation,
            **methods,
        ),
        cost=cost,
        request=request,
    )
    return Response(dumps({"robot_id": loaded.id, **grid}), media_type="application/json")
