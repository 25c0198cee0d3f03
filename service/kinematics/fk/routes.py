"""HTTP route of forward kinematics: where the end effector settles for given cable lengths."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.responses import Response

from service.keys.deps import AuthenticatedRoute
from service.kinematics.deps import KinematicsCallDep
from service.kinematics.fk import service
from service.kinematics.fk.schemas import FKRequest, FKResponse
from service.kit.compute import compute_of
from service.kit.responses import problem_responses

router = APIRouter(prefix="/api/v1/robots", tags=["kinematics"], route_class=AuthenticatedRoute)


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
async def forward_kinematics(
    body: FKRequest, call: KinematicsCallDep, request: Request
) -> Response:
    content = await service.answer(body, call, compute_of(request), request)
    return Response(content, media_type="application/json")
