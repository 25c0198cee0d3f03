"""HTTP route of forward kinematics: where the end effector settles for given cable lengths."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

from service.kinematics import forward
from service.kinematics.forward_deps import FKCallDep
from service.kinematics.forward_schemas import FKRequest, FKResponse
from service.kit.responses import dumps, problem_responses
from service.kit.routing import FastJSONRoute

router = APIRouter(prefix="/api/v1/robots", tags=["kinematics"], route_class=FastJSONRoute)

# As for `ik`: small batches on the event loop, those that arrive together in one core call;
# large ones in the thread pool so that the loop keeps answering. An FK call costs more than an
# IK call (measured on the `paper` robot, a loaded 2-core machine: 2.6 ms for one set, 3.4 ms
# for 32), hence the lower bound.
INLINE_SETS = 32


@router.post(
    "/{robot_id}/fk", response_model=FKResponse,
    responses=problem_responses(400, 401, 403, 404, 413, 422),
    summary="Forward kinematics: where the end effector settles for given cable lengths",
    description="For each set of unstrained cable lengths L0 (what the winches paid out), the "
    "end-effector position and the cable forces of the exact static equilibrium with sagging "
    "cables (the `coupled` statics; `cable_model=straight`: weightless cables), in one "
    "vectorised core call. Tension limits are reported (`within_limits`), not enforced. A set "
    "with the wrong number of lengths, or a non-finite or non-positive length, is 422 naming "
    "`cable_lengths[i]` (`cable_lengths[i][j]`). Scope `read`.")
async def forward_kinematics(body: FKRequest, call: FKCallDep) -> Response:
    ik, loaded = call.ik.services, call.ik.loaded
    robot, solved_id = loaded.robot, loaded.id
    forward.check_size(body, robot, ik.settings.max_poses, ik.settings.max_pose_cables)
    forward.check_shape(body, robot)
    if len(body.cable_lengths) <= INLINE_SETS:
        result = await call.batcher.solve(robot, solved_id, body)
        content = dumps(forward.columns(result, solved_id, body))
    else:
        content = await run_in_threadpool(
            lambda: dumps(forward.solve(robot, solved_id, body)))
    return Response(content, media_type="application/json")
