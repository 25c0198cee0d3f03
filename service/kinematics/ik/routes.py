"""HTTP route of inverse kinematics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.responses import Response

from service.keys.deps import require_read
from service.kinematics.deps import KinematicsCallDep
from service.kinematics.ik import service
from service.kinematics.ik.schemas import IKRequest, IKResponse
from service.kit.compute import compute_of
from service.kit.responses import problem_responses
from service.kit.routing import json_route

# The read token is checked before the body is read (service.kit.routing).
router = APIRouter(
    prefix="/api/v1/robots", tags=["kinematics"], route_class=json_route(require_read)
)


@router.post(
    "/{robot_id}/ik",
    response_model=IKResponse,
    responses=problem_responses(400, 401, 403, 404, 409, 413, 415, 422, 503, 504),
)
async def inverse_kinematics(
    body: IKRequest, call: KinematicsCallDep, request: Request
) -> Response:
    """Cable lengths, sag and tensions for a batch of poses, in one vectorised core call;
    with `surrogate`, also the model's predicted sag and cable length (the methods left out
    are then the surrogate's; one set to another value is 422 unless
    `allow_physics_mismatch`). `statics` left out (and not the surrogate's) is the robot
    revision's default, which its physics report chose; the answer says which."""
    content = await service.answer(body, call, compute_of(request), request)
    return Response(content, media_type="application/json")
