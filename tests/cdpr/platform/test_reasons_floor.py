"""The floor checks of cdpr.reasons on a platform robot: a cable's lowest point is measured from
its own attachment point B_i, not from the platform's origin."""

from __future__ import annotations

import numpy as np

from cdpr import presets
from cdpr.platform.pose import attachment_points
from cdpr.reasons import ik_reasons, lowest_points
from cdpr.statics import inverse_kinematics


def test_lowest_points_start_at_each_attachment() -> None:
    robot = presets.cogiro()
    poses = np.array([[0.0, 0.0, 2.0, 0.0, 0.0, 0.0], [1.0, -0.5, 2.5, 0.05, -0.04, 0.1]])
    result = inverse_kinematics(robot, poses)
    assert np.all(result.ok)
    low = lowest_points(robot, result)
    ends = attachment_points(robot, poses)[:, :, 2]
    w = robot.weight_per_length
    leaves_up = result.vertical_force - w * result.cable_length >= 0
    # A cable that leaves B_i upward is lowest at B_i itself; one that leaves it downward dips
    # below B_i (never above it).
    np.testing.assert_allclose(low[leaves_up], ends[leaves_up], rtol=0, atol=1e-12)
    assert np.all(low[~leaves_up] <= ends[~leaves_up] + 1e-12)
    # cogiro's attachments sit at z = 0 and z = 1 m in the platform frame: the lowest points
    # follow them, which the platform's origin alone would not.
    assert np.ptp(low[0]) > 0.9


def test_a_floor_just_below_the_platform_keeps_its_poses() -> None:
    robot = presets.cogiro()
    pose = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
    result = inverse_kinematics(robot, pose)
    assert np.all(result.ok)
    # Every cable leaves its attachment (z = 1 m or 2 m) upward toward anchors at 5.5 m: a floor
    # 1 cm below the platform's origin is above no cable.
    kept, reason = ik_reasons(robot, result, floor=0.99)
    assert kept.ok.all() and reason[0] is None
