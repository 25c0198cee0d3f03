"""Turn a validated request into one ``cdpr.statics.inverse_kinematics`` call, and back."""

from __future__ import annotations

from typing import Any

import numpy as np

from cdpr.cancel import StopReason
from cdpr.reasons import ik_reasons, split_sag, unit_hints
from cdpr.robot import Robot
from cdpr.statics import IK_COLUMNS, IKResult, inverse_kinematics
from cdpr.surrogate import SagModel, predict_sag
from service.kinematics.schemas import IKRequest
from service.kit.errors import PayloadTooLarge, invalid_from_value_error

ALL_COLUMNS = ("status", *IK_COLUMNS)  # `status` always
# The sag of elastic cables split (cdpr.reasons.split_sag): sag_length = sag_curve - stretch.
SPLIT_COLUMNS = ("elastic_stretch", "sag_curve")


def check_size(
    field: str, noun: str, n: int, n_cables: int, max_poses: int, max_pose_cables: int
) -> None:
    """413 beyond the request limits of ``ik`` and ``fk``: ``n`` rows of ``field`` (``noun``:
    what a row is), and rows x cables."""
    if n > max_poses:
        raise PayloadTooLarge(f"`{field}` holds {n} {noun}; the limit per request is {max_poses}")
    cells = n * n_cables
    if cells > max_pose_cables:
        raise PayloadTooLarge(
            f"`{field}` x cables is {n} x {n_cables} = {cells}; the limit "
            f"per request is {max_pose_cables} (CDPR_MAX_POSE_CABLES)"
        )


def solve(
    robot: Robot,
    robot_id: str,
    request: IKRequest,
    surrogate: SagModel | None = None,
    *,
    should_stop: StopReason | None = None,
) -> dict[str, Any]:
    """Columns ready for orjson (NaN -> null): numpy arrays for numbers, lists for status."""
    poses = np.asarray(request.poses, dtype=np.float64).reshape(-1, 3)
    return columns(
        compute(robot, poses, request, should_stop=should_stop),
        robot_id,
        request,
        surrogate,
        robot=robot,
    )


def compute(
    robot: Robot, poses: np.ndarray, request: IKRequest, *, should_stop: StopReason | None = None
) -> IKResult:
    """One vectorised core call for the poses (n, 3); ``should_stop`` as the core's (the
    compute pool's deadline and disconnect, service.kit.compute)."""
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
    its predicted sag, clipped at zero for ``robot``'s inextensible cables, and the cable
    length it implies). With ``robot``: a pose whose cable dips below the floor is made
    ``infeasible``, every pose not ``ok`` gets its ``reason``, the batch its ``hints``
    (``cdpr.reasons``), and the sag is split into stretch and curve."""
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
    names = (
        ALL_COLUMNS
        if wanted is None
        else [name for name in ALL_COLUMNS if name in wanted or name == "status"]
    )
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
        predicted = predict_sag(surrogate, result, robot=robot)
        if wanted is None or "sag_predicted" in wanted:
            out["sag_predicted"] = predicted.sag
        if wanted is None or "cable_length_predicted" in wanted:
            out["cable_length_predicted"] = predicted.cable_length
    return out
