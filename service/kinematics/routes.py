"""HTTP route of inverse kinematics."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

from service.kinematics import service
from service.kinematics.deps import IKCallDep
from service.kinematics.schemas import IKRequest, IKResponse
from service.kit.prometheus import IK_POSES
from service.kit.responses import dumps, problem_responses
from service.kit.routing import FastJSONRoute
from service.models.surrogates import Surrogate, with_surrogate_physics

router = APIRouter(prefix="/api/v1/robots", tags=["kinematics"], route_class=FastJSONRoute)

# Small batches are solved on the event loop (a thread hop costs more than the solve), those
# that arrive together in one core call (batching.py); large ones in the thread pool so that
# the loop keeps answering.
INLINE_POSES = 256


@router.post("/{robot_id}/ik", response_model=IKResponse,
             responses=problem_responses(400, 401, 403, 404, 413, 422))
async def inverse_kinematics(body: IKRequest, call: IKCallDep) -> Response:
    """Cable lengths, sag and tensions for a batch of poses, in one vectorised core call;
    with `surrogate`, also the model's predicted sag and cable length (the methods left out
    are then the surrogate's; one set to another value is 422 unless
    `allow_physics_mismatch`)."""
    ik, loaded = call.services, call.loaded
    settings = ik.settings
    service.check_size(body, settings.max_poses)
    robot, solved_id = loaded.robot, loaded.id
    service.check_cells(body, robot, settings.max_pose_cables)
    surrogate: Surrogate | None = None
    if body.surrogate is not None:
        surrogate = await ik.surrogates.for_request(call.principal, body.surrogate, robot)
        body = with_surrogate_physics(body, surrogate,
                                      allow_mismatch=body.allow_physics_mismatch)
    if len(body.poses) <= INLINE_POSES:
        result = await ik.batcher.solve(robot, solved_id, body)
        content = dumps(service.columns(result, solved_id, body, surrogate, robot=robot))
    else:
        content = await run_in_threadpool(
            lambda: dumps(service.solve(robot, solved_id, body, surrogate)))
    IK_POSES.labels(body.cable_model, body.tension_method, body.statics).inc(len(body.poses))
    return Response(content, media_type="application/json")
