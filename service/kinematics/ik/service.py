"""Inverse kinematics as a use-case: a validated ``ik`` body (of the route or of a stream's
message) turned into one ``cdpr.statics.inverse_kinematics`` call, and back into columns."""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import numpy as np
from starlette.requests import Request

from cdpr.cancel import StopReason
from cdpr.costs import estimate_ik_seconds
from cdpr.reasons import ik_reasons, split_sag, unit_hints
from cdpr.robot import Robot
from cdpr.statics import IK_COLUMNS, IKResult, inverse_kinematics
from cdpr.surrogate import SagModel, predict_sag
from service.kinematics.batching import Batcher
from service.kinematics.deps import IKBatcher, KinematicsCall
from service.kinematics.ik.schemas import IKRequest
from service.kinematics.poses import check_poses, pose_rows, widen
from service.kit.compute import ComputePool
from service.kit.errors import invalid_from_value_error
from service.kit.prometheus import IK_POSES
from service.kit.responses import dumps
from service.models.surrogates import Surrogate, with_surrogate_physics
from service.robots.defaults import with_default_statics

ALL_COLUMNS = ("status", "poses", *IK_COLUMNS)  # `status` always
# Columns of platform robots only, unless the request's `fields` asks for them: a point-mass
# robot's answer is the one it always was.
PLATFORM_COLUMNS = frozenset({"poses", "residual_moment"})
# The sag of elastic cables split (cdpr.reasons.split_sag): sag_length = sag_curve - stretch.
SPLIT_COLUMNS = ("elastic_stretch", "sag_curve")

# Requests of at most this many poses whose estimated cost is under the pool's inline
# threshold (cdpr.costs) are solved on the event loop, where a thread hop would cost more than
# the solve, those that arrive together in one core call (service.kinematics.batching); the
# rest in the bounded compute pool (service.kit.compute), admitted by their estimated cost and
# stopped at the request deadline or when the client goes away.
INLINE_POSES = 256


async def answer(
    body: IKRequest, call: KinematicsCall, pool: ComputePool, request: Request | None
) -> bytes:
    """The JSON answer of an ``ik`` body: the route's, and each message's of the stream
    (service.kinematics.stream); ``request``: stop the computation when its client goes away
    (None: no such watch)."""
    services, loaded = call.services, call.loaded
    robot, solved_id = loaded.robot, loaded.id
    call.check_size("poses", "poses", len(body.poses))
    check_poses(robot, body.poses, "poses")
    surrogate: Surrogate | None = None
    if body.surrogate is not None:
        surrogate = await services.surrogates.for_request(call.principal, body.surrogate, robot)
        body = with_surrogate_physics(body, surrogate, allow_mismatch=body.allow_physics_mismatch)
    # Left out (and not the surrogate's): the robot revision's default, which its physics
    # report chose; the answer's `statics` says which.
    body = with_default_statics(
        body, loaded, surrogate_physics=None if surrogate is None else surrogate.physics
    )
    cost = estimate_ik_seconds(len(body.poses), robot.n_cables, body.cable_model, body.statics)
    if len(body.poses) <= INLINE_POSES and pool.is_inline(cost):
        result = await services.ik_batcher.solve(robot, solved_id, body)
        content = dumps(columns(result, solved_id, body, surrogate, robot=robot))
    else:
        final = body
        content = await pool.run(
            lambda stop: dumps(solve(robot, solved_id, final, surrogate, should_stop=stop)),
            cost=cost,
            request=request,
        )
    IK_POSES.labels(body.cable_model, body.tension_method, body.statics).inc(len(body.poses))
    return content


def _poses(body: IKRequest) -> np.ndarray:
    return pose_rows(body.poses)


def _split(body: IKRequest) -> tuple[Hashable, np.ndarray, int]:
    poses = _poses(body)
    return (body.cable_model, body.tension_method, body.statics), poses, len(poses)


def _solve_group(robot: Robot, body: IKRequest, items: list[np.ndarray]) -> IKResult:
    size = max(item.shape[1] for item in items)  # 3-number poses beside 6-number ones
    return compute(robot, np.concatenate([widen(item, size) for item in items]), body)


def ik_batcher() -> IKBatcher:
    """The batcher of small IK requests: one core call per robot revision and methods."""
    return Batcher(_split, _solve_group)


def solve(
    robot: Robot,
    robot_id: str,
    request: IKRequest,
    surrogate: SagModel | None = None,
    *,
    should_stop: StopReason | None = None,
) -> dict[str, Any]:
    """Columns ready for orjson (NaN -> null): numpy arrays for numbers, lists for status."""
    return columns(
        compute(robot, _poses(request), request, should_stop=should_stop),
        robot_id,
        request,
        surrogate,
        robot=robot,
    )


def compute(
    robot: Robot, poses: np.ndarray, request: IKRequest, *, should_stop: StopReason | None = None
) -> IKResult:
    """One vectorised core call for the poses (n, 3) or, of a platform robot, (n, 6);
    ``should_stop`` as the core's (the compute pool's deadline and disconnect,
    service.kit.compute)."""
    try:
        # Degenerate and infeasible poses are reported per row by `status`; numpy's floating-
        # point warnings about them would only be noise in the server log.
        with np.errstate(all="ignore"):
            return inverse_kinematics(
                robot,
                poses,
                cable_model=request.cable_model,
                tension_method=request.tension_method,
                statics=request.statics,
                should_stop=should_stop,
            )
    except ValueError as error:
        raise invalid_from_value_error(error) from None


def within_limits(result: IKResult, robot: Robot) -> np.ndarray:
    """Per pose: True where every cable's tension at the anchor and at the end effector lies
    within the robot's tension limits (to 1e-9 of the range), False where one does not, NaN
    (null) where the pose is not ``ok``. Under decoupled statics the limits bound the straight
    model's tensions, so an ``ok`` pose can have an end-effector tension under the lower limit
    (the catenary's tension at P is smaller by about the weight of the cable below it)."""
    low, high = (float(v) for v in robot.tension_limits)
    slack = 1e-9 * (high - low)
    ends = np.concatenate([result.tension_anchor, result.tension_effector], axis=1)
    inside = np.all((ends >= low - slack) & (ends <= high + slack), axis=1)
    return np.where(result.ok, inside.astype(np.float64), np.nan)


def columns(
    result: IKResult,
    robot_id: str,
    request: IKRequest,
    surrogate: SagModel | None = None,
    *,
    robot: Robot | None = None,
) -> dict[str, Any]:
    """The response body of a request from its rows of a core result (and, with a surrogate,
    its predicted sag, clipped at zero for ``robot``'s inextensible cables, the cable length
    it implies and which poses lie outside the model's training box). With ``robot``: a pose
    whose cable dips below the floor is made ``infeasible``, every pose not ``ok`` gets its
    ``reason``, the batch its ``hints`` (``cdpr.reasons``), and the sag is split into stretch
    and curve."""
    reason = None
    hints: list[str] = []
    if robot is not None:
        result, reason = ik_reasons(robot, result)
        hints = unit_hints(robot, result.poses, reason)
    out: dict[str, Any] = {
        "robot_id": robot_id,
        "n_poses": int(result.poses.shape[0]),
        "cable_model": request.cable_model,
        "tension_method": request.tension_method,
        "statics": request.statics,
    }
    wanted = None if request.fields is None else set(request.fields)
    platform = robot is not None and robot.platform is not None
    names = [
        name
        for name in ALL_COLUMNS
        if name == "status"
        or (name in wanted if wanted is not None else platform or name not in PLATFORM_COLUMNS)
    ]
    out.update(result.to_columns(names, as_lists=False))
    if reason is not None:
        out["reason"] = reason.tolist()
        out["hints"] = hints
        split = [name for name in SPLIT_COLUMNS if wanted is None or name in wanted]
        if split:
            stretch, curve = split_sag(robot, result)  # type: ignore[arg-type]
            values = {"elastic_stretch": stretch, "sag_curve": curve}
            for name in split:
                out[name] = np.ascontiguousarray(values[name])
    if robot is not None and (wanted is None or "tensions_within_limits" in wanted):
        flags = within_limits(result, robot)
        out["tensions_within_limits"] = [None if np.isnan(v) else bool(v) for v in flags]
    if surrogate is not None:
        predicted = predict_sag(surrogate, result, robot=robot, fallback=request.surrogate_fallback)
        if wanted is None or "sag_predicted" in wanted:
            out["sag_predicted"] = predicted.sag
        if wanted is None or "cable_length_predicted" in wanted:
            out["cable_length_predicted"] = predicted.cable_length
        if wanted is None or "out_of_domain" in wanted:
            out["out_of_domain"] = predicted.out_of_domain.tolist()
    return out
