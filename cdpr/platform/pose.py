"""Poses of a rigid platform: position and orientation, vectorised over poses.

A pose is ``[x, y, z, roll, pitch, yaw]`` (m, rad): the origin p of the platform frame and its
orientation R = Rz(yaw) Ry(pitch) Rx(roll), extrinsic x, then y, then z, which is
``scipy.spatial.transform.Rotation.from_euler("xyz", [roll, pitch, yaw])``. Three numbers mean
zero orientation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from cdpr.geometry import as_poses
from cdpr.robot import Robot
from cdpr.types import FloatArray

__all__ = [
    "as_platform_poses",
    "attachment_points",
    "orientation_error",
    "robot_poses",
    "rotation_matrices",
    "wrap_angles",
]


def as_platform_poses(robot: Robot, poses: ArrayLike) -> FloatArray:
    """Normalise one pose or a batch to a float (n, 6) array of platform poses.

    Parameters
    ----------
    robot : Robot
    poses : (3,), (6,), (n, 3) or (n, 6) array, m and rad
        Three numbers (x, y, z) mean zero orientation; six add (roll, pitch, yaw). A point-mass
        robot (no ``platform``) has no orientation: six numbers are an error for it.

    Returns
    -------
    (n, 6) array
        Non-finite values are kept (they become the status ``invalid`` downstream).
    """
    try:
        array = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            "`poses` must be an array of numbers of shape (3,), (6,), (n, 3) or (n, 6)"
        ) from None
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] not in (3, 6):
        raise ValueError(f"`poses` must have shape (3,), (6,), (n, 3) or (n, 6), got {array.shape}")
    if array.shape[1] == 6 and robot.platform is None:
        raise ValueError(
            "`poses` of a robot without a platform have 3 numbers (x, y, z), got 6: "
            "an orientation needs a `platform`"
        )
    if array.shape[1] == 3:
        array = np.concatenate([array, np.zeros((array.shape[0], 3))], axis=1)
    return array


def robot_poses(robot: Robot, poses: ArrayLike) -> FloatArray:
    """Poses as the robot takes them: (n, 3) for a point mass, (n, 6) for a platform."""
    if robot.platform is None:
        try:
            return as_poses(poses)
        except ValueError:
            as_platform_poses(robot, poses)  # names a 6-number pose as such
            raise
    return as_platform_poses(robot, poses)


def rotation_matrices(angles: ArrayLike) -> FloatArray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) of (n, 3) angles (roll, pitch, yaw), rad: (n, 3, 3).

    The same matrices as ``Rotation.from_euler("xyz", angles).as_matrix()``.
    """
    roll, pitch, yaw = np.moveaxis(np.asarray(angles, dtype=np.float64), -1, 0)
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    matrix = np.empty((*roll.shape, 3, 3))
    matrix[..., 0, 0] = cy * cp
    matrix[..., 0, 1] = cy * sp * sr - sy * cr
    matrix[..., 0, 2] = cy * sp * cr + sy * sr
    matrix[..., 1, 0] = sy * cp
    matrix[..., 1, 1] = sy * sp * sr + cy * cr
    matrix[..., 1, 2] = sy * sp * cr - cy * sr
    matrix[..., 2, 0] = -sp
    matrix[..., 2, 1] = cp * sr
    matrix[..., 2, 2] = cp * cr
    return matrix


def attachment_points(robot: Robot, poses: ArrayLike) -> FloatArray:
    """B_i = p + R b_i, the world points where the cables meet the platform: (n, m, 3), m.

    For a point-mass robot every B_i is the pose's point.
    """
    full = as_platform_poses(robot, poses)
    m = robot.n_cables
    if robot.platform is None:
        return np.broadcast_to(full[:, None, :3], (full.shape[0], m, 3)).copy()
    arms = np.einsum("nij,mj->nmi", rotation_matrices(full[:, 3:]), robot.platform.attachments)
    return full[:, None, :3] + arms


def wrap_angles(angles: ArrayLike) -> FloatArray:
    """Angles wrapped to (-pi, pi], rad."""
    values = np.asarray(angles, dtype=np.float64)
    wrapped = np.mod(values + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def orientation_error(rotation_a: ArrayLike, rotation_b: ArrayLike) -> FloatArray:
    """The angle of Ra^T Rb, rad in [0, pi]: how far two orientations are apart.

    Parameters
    ----------
    rotation_a, rotation_b : (..., 3, 3) arrays
        Rotation matrices (broadcast against each other).
    """
    a = np.asarray(rotation_a, dtype=np.float64)
    b = np.asarray(rotation_b, dtype=np.float64)
    relative = np.einsum("...ji,...jk->...ik", a, b)
    trace = np.trace(relative, axis1=-2, axis2=-1)
    # The skew part gives sin, the trace cos: atan2 keeps full precision near 0 and pi.
    skew = np.stack(
        [
            relative[..., 2, 1] - relative[..., 1, 2],
            relative[..., 0, 2] - relative[..., 2, 0],
            relative[..., 1, 0] - relative[..., 0, 1],
        ],
        axis=-1,
    )
    sine = 0.5 * np.linalg.norm(skew, axis=-1)
    cosine = 0.5 * (trace - 1.0)
    return np.arctan2(sine, cosine)
