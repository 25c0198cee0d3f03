"""Poses of a rigid platform, and the Platform value of a robot."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from cdpr import presets
from cdpr.platform import (
    as_platform_poses,
    attachment_points,
    orientation_error,
    robot_poses,
    rotation_matrices,
    wrap_angles,
)
from cdpr.robot import Platform, Robot


def test_rotation_matrices_are_scipys_extrinsic_xyz() -> None:
    angles = np.random.default_rng(1).uniform(-4.0, 4.0, size=(200, 3))
    expected = Rotation.from_euler("xyz", angles).as_matrix()
    assert_allclose(rotation_matrices(angles), expected, rtol=0, atol=1e-15)


def test_rotation_is_yaw_after_pitch_after_roll() -> None:
    roll, pitch, yaw = 0.3, -0.2, 1.1
    single = [
        Rotation.from_euler(axis, angle).as_matrix()
        for axis, angle in zip("xyz", (roll, pitch, yaw), strict=True)
    ]
    assert_allclose(
        rotation_matrices([[roll, pitch, yaw]])[0], single[2] @ single[1] @ single[0], atol=1e-15
    )


def test_three_numbers_are_zero_orientation() -> None:
    robot = presets.cogiro()
    poses = as_platform_poses(robot, [[0.0, 1.0, 2.0], [1.0, 0.0, 1.5]])
    assert poses.shape == (2, 6)
    assert_allclose(poses[:, 3:], 0.0, atol=0)
    assert as_platform_poses(robot, [0.0, 0.0, 1.0, 0.1, 0.2, 0.3]).shape == (1, 6)


@pytest.mark.parametrize("bad", [[1.0, 2.0], [[1.0, 2.0, 3.0, 4.0]], "x", [[[1.0, 2.0, 3.0]]]])
def test_bad_poses_name_the_field(bad: object) -> None:
    with pytest.raises(ValueError, match="`poses`"):
        as_platform_poses(presets.cogiro(), bad)


def test_point_mass_robot_refuses_an_orientation() -> None:
    with pytest.raises(ValueError, match=r"`poses`.*platform"):
        as_platform_poses(presets.paper(), [0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"`poses`.*platform"):
        robot_poses(presets.paper(), [0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert robot_poses(presets.paper(), [0.0, 0.0, 1.0]).shape == (1, 3)
    assert robot_poses(presets.cogiro(), [0.0, 0.0, 1.0]).shape == (1, 6)


def test_attachment_points() -> None:
    robot = presets.cogiro()
    assert robot.platform is not None
    pose = np.array([0.5, -0.3, 2.0, 0.1, -0.2, 0.7])
    expected = pose[:3] + Rotation.from_euler("xyz", pose[3:]).apply(
        robot.platform.attachments.copy()
    )
    assert_allclose(attachment_points(robot, pose)[0], expected, rtol=0, atol=1e-14)
    point = attachment_points(presets.paper(), [1.0, 2.0, 3.0])
    assert point.shape == (1, 4, 3)
    assert_allclose(point[0], np.tile([1.0, 2.0, 3.0], (4, 1)), atol=0)


def test_wrap_angles() -> None:
    values = np.array([0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 2 * np.pi + 0.1, -0.1])
    wrapped = wrap_angles(values)
    assert np.all((wrapped > -np.pi) & (wrapped <= np.pi))
    assert_allclose(wrapped, [0.0, np.pi, np.pi, np.pi, np.pi, 0.1, -0.1], atol=1e-12)


def test_orientation_error_is_the_relative_angle() -> None:
    rng = np.random.default_rng(2)
    a = Rotation.random(50, random_state=3)
    delta = rng.uniform(0.0, np.pi, size=50)
    axes = rng.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    b = a * Rotation.from_rotvec(axes * delta[:, None])
    assert_allclose(orientation_error(a.as_matrix(), b.as_matrix()), delta, rtol=0, atol=1e-12)
    tiny = Rotation.from_rotvec([1e-9, 0.0, 0.0]).as_matrix()
    assert_allclose(orientation_error(np.eye(3), tiny), 1e-9, rtol=1e-6, atol=0)


def test_platform_validation_names_the_field() -> None:
    robot = presets.cogiro()
    with pytest.raises(ValueError, match="`attachments`"):
        Platform(attachments=np.zeros((8, 2)))
    with pytest.raises(ValueError, match="`attachments`"):
        Platform(attachments=np.full((8, 3), np.nan))
    with pytest.raises(ValueError, match="`center_of_mass`"):
        Platform(attachments=np.zeros((8, 3)), center_of_mass=[0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match=r"`platform\.attachments`.*8"):
        robot.with_changes(platform=Platform(attachments=np.zeros((4, 3))))
    with pytest.raises(ValueError, match="`platform`"):
        robot.with_changes(platform="flat")


def test_platform_round_trips_and_point_mass_dict_is_unchanged() -> None:
    robot = presets.cogiro()
    data = robot.to_dict()
    assert set(data["platform"]) == {"attachments", "center_of_mass"}
    again = Robot.from_dict(data)
    assert again == robot and hash(again) == hash(robot)
    assert again.pose_size == 6
    paper = presets.paper()
    assert "platform" not in paper.to_dict()
    assert paper.pose_size == 3 and paper.platform is None
    flat = paper.with_changes(platform=Platform(attachments=np.zeros((4, 3))))
    assert flat != paper
    assert Robot.from_dict(paper.to_dict()) == paper
