"""Orientations for the workspace of a platform: one held constant, or a box of them to sample.

A constant-orientation map solves grid points (x, y, z) at one (roll, pitch, yaw); a dataset
samples positions in the workspace box and orientations in an ``orientation_box``. A point-mass
robot has no orientation: anything but the default (none) is an error for it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from cdpr.robot import Robot
from cdpr.types import FloatArray

__all__ = ["resolve_orientation", "resolve_orientation_box", "with_orientation"]


def _platform_only(robot: Robot, name: str) -> None:
    if robot.platform is None:
        raise ValueError(f"`{name}` needs a robot with a `platform` (a point mass has none)")


def resolve_orientation(robot: Robot, orientation: ArrayLike | None) -> FloatArray | None:
    """(3,) roll, pitch, yaw (rad), or None for zero; a ValueError names ``orientation``."""
    if orientation is None:
        return None
    _platform_only(robot, "orientation")
    try:
        angles = np.asarray(orientation, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("`orientation` must be 3 numbers (roll, pitch, yaw), rad") from None
    if angles.shape != (3,) or not np.all(np.isfinite(angles)):
        raise ValueError(
            f"`orientation` must be 3 finite numbers (roll, pitch, yaw), rad, got shape "
            f"{angles.shape}"
        )
    return angles


def resolve_orientation_box(
    robot: Robot, orientation_box: ArrayLike | None
) -> tuple[FloatArray, FloatArray] | None:
    """The orientation box ((3,), (3,)) of (roll, pitch, yaw), rad, with min <= max (equal:
    that angle held), or None for zero orientation."""
    if orientation_box is None:
        return None
    _platform_only(robot, "orientation_box")
    try:
        low, high = (np.asarray(b, dtype=np.float64) for b in orientation_box)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError("`orientation_box` must be a pair (min, max) of 3 angles, rad") from None
    if low.shape != (3,) or high.shape != (3,):
        raise ValueError("`orientation_box` must be a pair (min, max) of 3 angles, rad")
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))) or np.any(low > high):
        raise ValueError("`orientation_box` must be finite with min <= max on every angle")
    return low, high


def with_orientation(points: ArrayLike, orientation: FloatArray | None) -> FloatArray:
    """Points (n, 3) as poses (n, 6) at one orientation; unchanged (n, 3) for None."""
    array = np.asarray(points, dtype=np.float64)
    if orientation is None:
        return array
    array = np.atleast_2d(array)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(
            f"`points` must have shape (n, 3) when an `orientation` is given, got {array.shape}"
        )
    return np.concatenate([array, np.broadcast_to(orientation, (array.shape[0], 3))], axis=1)
