"""Straight-line cable geometry of a rigid platform, vectorised over poses and cables.

Cable i runs from its anchor A_i to B_i = p + R b_i. The chords, directions and spans are the
point mass's (:class:`cdpr.geometry.CableGeometry`) with B_i in place of P; what a platform adds
is the moment balance about its origin p. The straight wrench matrix has the columns
[u_i; (R b_i) x u_i] and the load is [W; (R c) x W], W = (0, 0, -m g) + F_ext acting at the
centre of mass p + R c (PHYSICS.md, "Rigid platforms"). A platform whose attachments and centre
of mass are all at its origin is a point mass: its moment equations hold identically and are
left out, so it solves the point mass's three equations.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from cdpr.geometry import CableGeometry, cable_geometry, chords
from cdpr.platform.pose import as_platform_poses, rotation_matrices
from cdpr.robot import Robot
from cdpr.types import FloatArray

__all__ = ["PlatformGeometry", "platform_geometry", "robot_geometry"]


@dataclass(frozen=True)
class PlatformGeometry(CableGeometry):
    """:class:`~cdpr.geometry.CableGeometry` of a platform robot.

    Attributes (beyond the base class's, whose chords run from B_i to A_i)
    ----------
    poses : (n, 6) array, m and rad
    arms : (n, m, 3) array, m
        R b_i, from the platform's origin p to B_i.
    mass_arm : (n, 3) array, m
        R c, from p to the centre of mass.
    moments : bool
        The moment equations are part of the statics (False for a platform that is a point).
    """

    arms: FloatArray
    mass_arm: FloatArray
    moments: bool

    @property
    def lever_arms(self) -> FloatArray | None:
        return self.arms if self.moments else None

    @property
    def effector_points(self) -> FloatArray:
        return self.poses[:, None, :3] + self.arms

    @cached_property
    def structure_matrix(self) -> FloatArray:
        """(n, 6, m) wrench matrix, columns [u_i; (R b_i) x u_i] ((n, 3, m) without moments)."""
        unit = self.unit
        force = np.swapaxes(unit, 1, 2)
        if not self.moments:
            return np.ascontiguousarray(force)
        moment = np.swapaxes(np.cross(self.arms, unit), 1, 2)
        return np.concatenate([force, moment], axis=1)

    def load(self, robot: Robot) -> FloatArray:
        """(n, 6): [W; (R c) x W], N and N m ((n, 3) without moments)."""
        n = self.poses.shape[0]
        force = np.broadcast_to(robot.wrench, (n, 3))
        if not self.moments:
            return force
        return np.concatenate([force, np.cross(self.mass_arm, force)], axis=1)

    def residual_moment(self, robot: Robot, forces: FloatArray) -> FloatArray:
        """(n,) |sum_i (R b_i) x f_i + (R c) x W|, N m, for cable forces f_i (n, m, 3) on B_i."""
        moment = np.sum(np.cross(self.arms, forces), axis=1)
        moment += np.cross(self.mass_arm, robot.wrench)
        return np.sqrt(np.sum(moment * moment, axis=1))


def platform_geometry(robot: Robot, poses: ArrayLike) -> PlatformGeometry:
    """Chords from every attachment point to its anchor, and the lever arms, at every pose.

    Parameters
    ----------
    robot : Robot
        With a ``platform``.
    poses : (3,), (6,), (n, 3) or (n, 6) array, m and rad
    """
    platform = robot.platform
    if platform is None:
        raise ValueError("`robot` has no `platform`")
    full = as_platform_poses(robot, poses)
    finite = np.all(np.isfinite(full), axis=1)
    safe = np.where(finite[:, None], full, 0.0) if not np.all(finite) else full
    rotation = rotation_matrices(safe[:, 3:])
    arms = np.einsum("nij,mj->nmi", rotation, platform.attachments)
    mass_arm = rotation @ platform.center_of_mass
    vectors = robot.anchors[None, :, :] - (safe[:, None, :3] + arms)
    return PlatformGeometry(
        poses=full,
        **chords(vectors[..., 0], vectors[..., 1], vectors[..., 2], finite),
        arms=arms,
        mass_arm=mass_arm,
        moments=not platform.is_point,
    )


def robot_geometry(robot: Robot, poses: ArrayLike) -> CableGeometry:
    """The cable geometry of any robot: a point mass's or a platform's
    (:class:`PlatformGeometry`)."""
    if robot.platform is None:
        return cable_geometry(robot, poses)
    return platform_geometry(robot, poses)
