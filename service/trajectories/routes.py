"""HTTP route of trajectory evaluation."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from starlette.responses import Response

from cdpr.cancel import call_cancellable
from service.keys.deps import AuthenticatedRoute, ReadPrincipal
from service.kit.compute import ShouldStop, compute_of
from service.kit.deps import SettingsDep
from service.kit.errors import InvalidInput
from service.kit.responses import dumps, problem_responses
from service.models.deps import SurrogateDep
from service.models.surrogates import Surrogate, with_surrogate_physics
from service.robots.defaults import with_default_statics
from service.robots.deps import RobotDep
from service.trajectories import service
from service.trajectories.schemas import TrajectoryRequest

router = APIRouter(prefix="/api/v1/robots", tags=["trajectories"], route_class=AuthenticatedRoute)

# A plot of more nodes than this is refused (413): rendering is far slower than solving.
MAX_PLOT_NODES = 20_000


@router.post(
    "/{robot_id}/trajectories/evaluate",
    responses={
        **problem_responses(400, 401, 403, 404, 409, 413, 422, 503, 504),
        200: {
            "content": {"application/json": {}, "image/png": {}},
            "description": "Per-node columns and a summary, or the plot as PNG",
        },
    },
)
async def evaluate_trajectory(
    body: TrajectoryRequest,
    principal: ReadPrincipal,
    loaded: RobotDep,
    settings: SettingsDep,
    surrogates: SurrogateDep,
    format: Annotated[Literal["json", "png"], Query(description="json or a PNG plot")] = "json",
    plot: Annotated[
        Literal["sag", "lengths", "tensions", "position_error"],
        Query(
            description="Which plot, with format=png (`position_error`: mm, one line per model "
            "of the body's `position_error`)"
        ),
    ] = "sag",
    *,
    request: Request,
) -> Response:
    """Solve every node of a path (nodes outside the workspace are flagged, not dropped); with
    `surrogate`, compare its sag (the methods left out are then the surrogate's; one set to
    another value is 422 unless `allow_physics_mismatch`; `statics` left out otherwise is the
    robot revision's default, and the answer says which); with `position_error`, how far each
    cable model's lengths put the end effector from every node. The solve and the plot run in
    the compute pool: admitted by their estimated cost (503 beyond the budget), stopped at the
    request deadline (504) or when the client leaves."""
    service.check_position_error(body.position_error, body.surrogate is not None)
    if format == "png" and plot == "position_error" and not body.position_error:
        raise InvalidInput.at(
            ("query", "plot"),
            "`plot=position_error` needs the models in the body's `position_error`",
        )
    surrogate: Surrogate | None = None
    if body.surrogate is not None:
        surrogate = await surrogates.for_request(principal, body.surrogate, loaded.robot)
        body = with_surrogate_physics(body, surrogate, allow_mismatch=body.allow_physics_mismatch)
    body = with_default_statics(
        body, loaded, surrogate_physics=None if surrogate is None else surrogate.physics
    )
    limit = MAX_PLOT_NODES if format == "png" else settings.max_poses
    robot = loaded.robot
    service.check_in_frame(robot, body)
    path = service.build_path(body, limit, robot)
    pool = compute_of(request)
    cost = service.estimate_seconds(robot, body, path, surrogate, plot=format == "png")

    def solve(stop: ShouldStop) -> bytes:
        # The plot renders here too, in the pool's thread, off the event loop.
        result = call_cancellable(stop, service.evaluate_path, robot, body, path, surrogate)
        if format == "png":
            return service.png(result, plot, robot)
        return dumps(service.columns(result, loaded.id, body, robot))

    content = await pool.run(solve, cost=cost, request=request)
    return Response(content, media_type="image/png" if format == "png" else "application/json")
