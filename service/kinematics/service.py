"""Turn a validated request into one ``cdpr.statics.inverse_kinematics`` call, and back."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.robot import Robot
from cdpr.statics import IKResult, inverse_kinematics
from service.kinematics.schemas import IKRequest
from service.kit.errors import PayloadTooLarge, invalid_from_value_error

PER_CABLE_FIELDS = ("chord_length", "cable_length", "sag_length", "max_deflection",
                    "horizontal_tension", "vertical_force", "tension_anchor", "tension_effector")
COLUMNS = (*PER_CABLE_FIELDS, "residual_force")
PREDICTED_FIELDS = ("sag_predicted", "cable_length_predicted")


class SagSurrogate(Protocol):
    def predict(self, X: ArrayLike) -> NDArray[np.float64]: ...


def check_size(request: IKRequest, max_poses: int) -> None:
    if len(request.poses) > max_poses:
        raise PayloadTooLarge(
            f"`poses` holds {len(request.poses)} poses; the limit per request is {max_poses}")


def check_cells(request: IKRequest, robot: Robot, max_pose_cables: int) -> None:
    cells = len(request.poses) * robot.n_cables
    if cells > max_pose_cables:
        raise PayloadTooLarge(
            f"`poses` x cables is {len(request.poses)} x {robot.n_cables} = {cells}; the limit "
            f"per request is {max_pose_cables} (CDPR_MAX_POSE_CABLES)")


def solve(robot: Robot, robot_id: str, request: IKRequest,
          surrogate: SagSurrogate | None = None) -> dict[str, Any]:
    """Columns ready for orjson (NaN -> null): numpy arrays for numbers, lists for status."""
    poses = np.asarray(request.poses, dtype=np.float64).reshape(-1, 3)
    return columns(compute(robot, poses, request), robot_id, request, surrogate)


def compute(robot: Robot, poses: np.ndarray, request: IKRequest) -> IKResult:
    """One vectorised core call for the poses (n, 3)."""
    try:
        # Degenerate and infeasible poses are reported per row by `status`; numpy's floating-
        # point warnings about them would only be noise in the server log.
        with np.errstate(all="ignore"):
            return inverse_kinematics(robot, poses, cable_model=request.cable_model,
                                      tension_method=request.tension_method,
                                      statics=request.statics)
    except ValueError as error:
        raise invalid_from_value_error(error) from None


def columns(result: IKResult, robot_id: str, request: IKRequest,
            surrogate: SagSurrogate | None = None) -> dict[str, Any]:
    """The response body of a request from its rows of a core result (and, with a surrogate,
    its predicted sag and the cable length it implies)."""
    out: dict[str, Any] = {
        "robot_id": robot_id,
        "n_poses": int(result.poses.shape[0]),
        "cable_model": request.cable_model,
        "tension_method": request.tension_method,
        "statics": request.statics,
        "status": np.asarray(result.status).tolist(),
    }
    wanted = (*COLUMNS, *PREDICTED_FIELDS) if request.fields is None else set(request.fields)
    for name in COLUMNS:
        if name in wanted:
            out[name] = np.ascontiguousarray(getattr(result, name), dtype=np.float64)
    if surrogate is not None:
        # The surrogate replaces the catenary only: the chord is exact (docs/physics.md), and a
        # pose the exact solve rejects gets nulls, as in every other column.
        sag = np.asarray(surrogate.predict(result.poses), dtype=np.float64)
        sag = np.where(np.asarray(result.ok)[:, None], sag.reshape(result.chord_length.shape),
                       np.nan)
        if "sag_predicted" in wanted:
            out["sag_predicted"] = np.ascontiguousarray(sag)
        if "cable_length_predicted" in wanted:
            out["cable_length_predicted"] = np.ascontiguousarray(result.chord_length + sag)
    return out
