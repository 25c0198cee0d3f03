"""Pose fields of the kinematics requests: 3 numbers for a point-mass robot, 3 or 6 for a
robot with a rigid platform (``[x, y, z, roll, pitch, yaw]``, m and rad; three numbers are zero
orientation, ``cdpr.platform.pose``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import AfterValidator, Field

from cdpr.robot import Robot
from service.kit.errors import InvalidInput, problem_entry
from service.kit.schemas import Coordinate

POSE_DESCRIPTION = (
    "[x, y, z] (m, world frame, z up) for a point-mass robot; for a robot with a `platform` "
    "also [x, y, z, roll, pitch, yaw] (m, rad: R = Rz(yaw) Ry(pitch) Rx(roll)), three numbers "
    "meaning zero orientation"
)
# Errors named in one problem document at most: a batch of wrong poses is one answer.
SHOWN_ERRORS = 20


def _three_or_six(pose: list[float]) -> list[float]:
    if len(pose) not in (3, 6):
        raise ValueError(
            f"a pose has 3 numbers [x, y, z] or 6 [x, y, z, roll, pitch, yaw], got {len(pose)}"
        )
    return pose


Pose = Annotated[
    list[Coordinate],
    Field(
        min_length=3,
        max_length=6,
        description=POSE_DESCRIPTION,
        # 3 or 6 items, said in the schema as well (the validator below says it to the client).
        json_schema_extra={"anyOf": [{"maxItems": 3}, {"minItems": 6}]},
    ),
    AfterValidator(_three_or_six),
]


def check_poses(robot: Robot, poses: Sequence[Sequence[float]], field: str) -> None:
    """422 naming every ``field[i]`` of 6 numbers when ``robot`` is a point mass (a platform
    robot takes both sizes)."""
    if robot.platform is not None:
        return
    wrong = [i for i, pose in enumerate(poses) if len(pose) != 3]
    if not wrong:
        return
    message = (
        f"has {{}} numbers but robot {robot.name!r} is a point mass: its poses are [x, y, z] "
        "(an orientation needs a `platform`)"
    )
    errors = [
        problem_entry(("body", field, i), message.format(len(poses[i])))
        for i in wrong[:SHOWN_ERRORS]
    ]
    more = f" ({len(wrong)} poses in all)" if len(wrong) > 1 else ""
    raise InvalidInput(f"`{errors[0]['field']}` {errors[0]['message']}{more}", errors=errors)


def pose_rows(poses: Sequence[Sequence[float]]) -> np.ndarray:
    """The poses as a float array: (n, 3) when every pose has 3 numbers, else (n, 6) with
    zero orientation where a pose has 3."""
    if all(len(pose) == 3 for pose in poses):
        return np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((len(poses), 6))
    for i, pose in enumerate(poses):
        out[i, : len(pose)] = pose
    return out


def widen(rows: np.ndarray, size: int) -> np.ndarray:
    """``rows`` (n, 3) or (n, 6) as (n, ``size``): zero orientation added where missing."""
    if rows.shape[1] == size:
        return rows
    return np.concatenate([rows, np.zeros((rows.shape[0], size - rows.shape[1]))], axis=1)
