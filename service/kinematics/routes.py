"""HTTP route of inverse kinematics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

from service.keys.deps import ReadPrincipal
from service.kinematics import service
from service.kinematics.batching import IKBatcher
from service.kinematics.schemas import IKRequest, IKResponse
from service.kit.prometheus import IK_POSES
from service.kit.responses import dumps, problem_responses
from service.kit.routing import FastJSONRoute
from service.kit.settings import Settings
from service.models.surrogates import Surrogate
from service.models.surrogates import load_for_request as load_surrogate
from service.robots import service as robots
from service.robots.schemas import RobotRef

router = APIRouter(prefix="/api/v1/robots", tags=["kinematics"], route_class=FastJSONRoute)

# Small batches are solved on the event loop (a thread hop costs more than the solve), those
# that arrive together in one core call (batching.py); large ones in the thread pool so that
# the loop keeps answering.
INLINE_POSES = 256


@router.post("/{robot_id}/ik", response_model=IKResponse,
             responses=problem_responses(400, 401, 403, 404, 413, 422))
async def inverse_kinematics(
    robot_id: RobotRef,
    body: IKRequest,
    principal: ReadPrincipal,
    request: Request,
) -> Response:
    """Cable lengths, sag and tensions for a batch of poses, in one vectorised core call;
    with `surrogate`, also the model's predicted sag and cable length."""
    # app.state directly rather than more dependencies: this is the hot path.
    state = request.app.state
    settings: Settings = state.settings
    service.check_size(body, settings.max_poses)
    loaded = await robots.load_for_request(state.db, state.robot_cache, principal, robot_id)
    robot, solved_id = loaded.robot, loaded.id
    service.check_cells(body, robot, settings.max_pose_cables)
    surrogate: Surrogate | None = None
    if body.surrogate is not None:
        surrogate = await load_surrogate(state.db, principal, body.surrogate, robot)
    if len(body.poses) <= INLINE_POSES:
        batcher: IKBatcher = state.ik_batcher
        result = await batcher.solve(robot, solved_id, body)
        content = dumps(service.columns(result, solved_id, body, surrogate))
    else:
        content = await run_in_threadpool(
            lambda: dumps(service.solve(robot, solved_id, body, surrogate)))
    IK_POSES.labels(body.cable_model, body.tension_method, body.statics).inc(len(body.poses))
    return Response(content, media_type="application/json")
