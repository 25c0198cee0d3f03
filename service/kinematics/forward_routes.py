"""HTTP route of forward kinematics: where the end effector settles for given cable lengths."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.responses import Response

from cdpr.cancel import call_cancellable
from service.keys.deps import AuthenticatedRoute
from service.kinematics import forward, service
from service.kinematics.forward_deps import FKCallDep
from service.kinematics.forward_schemas import FKRequest, FKResponse
from service.kit.compute import compute_of, estimate_fk_seconds
from service.kit.responses import dumps, problem_responses

router = APIRouter(prefix="/api/v1/robots", tags=["kinematics"], route_class=AuthenticatedRoute)

# As for `ik`: small batches of known small cost on the event loop, those that arrive together
# in one core call; the rest in the bounded compute pool (service.kit.compute: admitted by
# estimated cost, stopped at the request deadline or when the client leaves). An FK call costs
# more than an IK call (measured on the `paper` robot, a loaded 2-core machine: 2.6 ms for one
# set, 3.4 ms for 32), hence the lower bound.
INLINE_SETS = 32


@router.post(
    "/{robot_id}/fk",
    response_model=FKResponse,
    responses=problem_responses(400, 401, 403, 404, 409, 413, 415, 422, 503, 504),
    summary="Forward kinematics: where the end effector settles for given cable lengths",
    description="For each set of unstrained cable lengths L0 (what the winches paid out), the "
    "end-effector position and the cable forces of the exact static equilibrium with sagging "
    "cables (the `coupled` statics; `cable_model=straight`: weightless cables), in one "
    "vectorised core call. Tension limits are reported (`within_limits`), not enforced. A set "
    "with the wrong number of lengths, or a non-finite or non-positive length, is 422 naming "
    "`cable_lengths[i]` (`cable_lengths[i][j]`). Scope `read`.",
)
async def forward_kinematics(body: FKRequest, call: FKCallDep, request: Request) -> Response:
    ik, loaded = call.ik.services, call.ik.loaded
    robot, solved_id = loaded.robot, loaded.id
    settings = ik.settings
    service.check_size(
        "cable_lengths",
        "sets",
        len(body.cable_lengths),
        robot.n_cables,
        settings.max_poses,
        settings.max_pose_cables,
    )
    forward.check_shape(body, robot)
    pool = compute_of(request)
    cost = estimate_fk_seconds(len(body.cable_lengths), robot.n_cables)
    if len(body.cable_lengths) <= INLINE_SETS and pool.is_inline(cost):
        result = await call.batcher.solve(robot, solved_id, body)
        content = dumps(forward.columns(result, solved_id, body, robot))
    else:
        content = await pool.run(
            lambda stop: dumps(call_cancellable(stop, forward.solve, robot, solved_id, body)),
            cost=cost,
            request=request,
        )
    return Response(content, media_type="application/json")
