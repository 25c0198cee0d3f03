"""Rigid platforms (6 DOF): poses with orientation and the cable geometry of a platform.

:func:`cdpr.statics.inverse_kinematics` solves a robot with a ``platform`` on the geometry built
here (:func:`platform_geometry`): the straight wrench matrix with the moments of the cables, the
same tension methods and the same decoupled and coupled statics as the point mass.
"""

from cdpr.platform.geometry import PlatformGeometry, platform_geometry, robot_geometry
from cdpr.platform.pose import (
    as_platform_poses,
    attachment_points,
    orientation_error,
    robot_poses,
    rotation_matrices,
    wrap_angles,
)

__all__ = [
    "PlatformGeometry",
    "as_platform_poses",
    "attachment_points",
    "orientation_error",
    "platform_geometry",
    "robot_geometry",
    "robot_poses",
    "rotation_matrices",
    "wrap_angles",
]
