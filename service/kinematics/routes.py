"""HTTP route of inverse kinematics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.responses import Response

from service.keys.deps import require_read
from service.kinematics import service
from service.kinematics.deps import IKCall, IKCallDep
from service.kinematics.schemas import IKRequest, IKResponse
from service.kit.compute import ComputePool, compute_of, estimate_ik_seconds
from service.kit.prometheus import IK_POSES
from service.kit.responses import dumps, problem_responses
from service.kit.routing import json_route
from service.models.surrogates import Surrogate, with_surrogate_physics
from service.robots.defaults import with_default_statics

# The read token is checked before the body is read (service.kit.routing).
router = APIRouter(
    prefix="/api/v1/robots", tags=["kinematics"], route_class=json_route(require_read)
)

# Work whose estimated cost is small (service.kit.compute: poses, cables, statics) is solved on
# the event loop (a thread hop costs more than the solve), requests that arrive together in one
# core call (batching.py); the rest in the bounded compute pool, admitted by its estimated cost
# and stopped at the request deadline or when the client goes away.
INLINE_POSES = 256


@router.post(
    "/{robot_id}/ik",
    response_model=IKResponse,
    responses=problem_responses(400, 401, 403, 404, 409, 413, 415, 422, 503, 504),
)
async def inverse_kinematics(body: IKRequest, call: IKCallDep, request: Request) -> Response:
    """Cable lengths, sag and tensions for a batch of poses, in one vectorised core call;
    with `surrogate`, also the model's predicted sag and cable length (the methods left out
    are then the surrogate's; one set to another value is 422 unless
    `allow_physics_mismatch`). `statics` left out (and not the surrogate's) is the robot
    revision's default, which its physics report chose; the answer says which."""
    content = await answer(body, call, compute_of(request), request)
    return Response(content, media_type="application/json")


async def answer(
    body: IKRequest, call: IKCall, pool: ComputePool, request: Request | None
) -> bytes:
    """The JSON answer of an ``ik`` body: the route's, and each message's of the stream
    (service.kinematics.stream); ``request``: stop the computation when its client goes away
    (None: no such watch)."""
    ik, loaded = call.services, call.loaded
    settings = ik.settings
    robot, solved_id = loaded.robot, loaded.id
    service.check_size(
        "poses",
        "poses",
        len(body.poses),
        robot.n_cables,
        settings.max_poses,
        settings.max_pose_cables,
    )
    surrogate: Surrogate | None = None
    if body.surrogate is not None:
        surrogate = await ik.surrogates.for_request(call.principal, body.surrogate, robot)
        body = with_surrogate_physics(body, surrogate, allow_mismatch=body.allow_physics_mismatch)
    # Left out (and not the surrogate's): the robot revision's default, which its physics
    # report chose; the answer's `statics` says which.
    body = with_default_statics(
        body, loaded, surrogate_physics=None if surrogate is None else surrogate.physics
    )
    cost = estimate_ik_seconds(len(body.poses), robot.n_cables, body.cable_model, body.statics)
    if len(body.poses) <= INLINE_POSES and pool.is_inline(cost):
        result = await ik.batcher.solve(robot, solved_id, body)
        content = dumps(service.columns(result, solved_id, body, surrogate, robot=robot))
    else:
        final = body
        content = await pool.run(
            lambda stop: dumps(service.solve(robot, solved_id, final, surrogate, should_stop=stop)),
            cost=cost,
            request=request,
        )
    IK_POSES.labels(body.cable_model, body.tension_method, body.statics).inc(len(body.poses))
    return content
