"""Inverse kinematics of rigid platforms, held against the per-pose reference (reference.py)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.platform import attachment_points, platform_geometry
from cdpr.robot import Platform, Robot
from cdpr.statics import IK_CABLE_COLUMNS, IK_COLUMNS, cable_curves, inverse_kinematics
from cdpr.tension import distribute
from tests.cdpr.platform import reference

METHODS = ("lp", "min_norm", "closed_form")
STATICS = ("decoupled", "coupled")


def cogiro_poses(count: int, seed: int, tilt: float = 0.15) -> np.ndarray:
    """Poses inside the cogiro box with orientations up to ``tilt`` rad about each axis."""
    robot = presets.cogiro()
    assert robot.workspace_box is not None
    low, high = robot.workspace_box
    rng = np.random.default_rng(seed)
    position = rng.uniform(low, high, size=(count, 3))
    return np.concatenate([position, rng.uniform(-tilt, tilt, size=(count, 3))], axis=1)


def test_cogiro_is_wrench_feasible_at_the_box_centre() -> None:
    robot = presets.cogiro()
    assert robot.workspace_box is not None
    centre = 0.5 * (robot.workspace_box[0] + robot.workspace_box[1])
    for statics in STATICS:
        for method in METHODS:
            result = inverse_kinematics(robot, centre, tension_method=method, statics=statics)
            assert result.status.tolist() == ["ok"], (statics, method)
    # Eight cables share the 245 N weight well inside [10, 720] N.
    tensions = distribute(robot, centre, "min_norm").tensions[0]
    assert np.all((tensions > 50.0) & (tensions < 200.0)), tensions


def test_wrench_matrix_is_the_references() -> None:
    robot = presets.cogiro()
    poses = cogiro_poses(20, seed=1, tilt=0.5)
    geometry = platform_geometry(robot, poses)
    load = geometry.load(robot)
    for p, pose in enumerate(poses):
        assert_allclose(
            geometry.structure_matrix[p], reference.wrench_matrix(robot, pose), rtol=0, atol=1e-14
        )
        assert_allclose(load[p], reference.platform_pose(robot, pose).load, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["lp", "min_norm"])
def test_straight_tensions_equal_the_references(method: str) -> None:
    robot = presets.cogiro()
    poses = cogiro_poses(20, seed=2, tilt=0.3)
    result = distribute(robot, poses, method)
    statuses = set()
    for p, pose in enumerate(poses):
        expected = reference.straight_tensions(robot, pose, method)
        statuses.add(result.status[p])
        if expected is None:
            assert result.status[p] == "infeasible", pose
            continue
        assert result.status[p] == "ok", pose
        assert_allclose(result.tensions[p], expected, rtol=0, atol=1e-6, err_msg=str(pose))
    assert "ok" in statuses


@pytest.mark.parametrize("method", ["lp", "min_norm"])
def test_decoupled_lengths_equal_the_references(method: str) -> None:
    robot = presets.cogiro()
    poses = cogiro_poses(12, seed=3)
    result = inverse_kinematics(robot, poses, tension_method=method, statics="decoupled")
    assert np.mean(result.ok) > 0.5
    for p in np.flatnonzero(result.ok):
        expected = reference.decoupled_lengths(robot, poses[p], method)
        assert expected is not None
        assert_allclose(result.cable_length[p], expected, rtol=0, atol=1e-9, err_msg=str(poses[p]))


@pytest.mark.parametrize("method", METHODS)
def test_coupled_balances_force_and_moment(method: str) -> None:
    robot = presets.cogiro()
    poses = cogiro_poses(10, seed=4)
    result = inverse_kinematics(robot, poses, tension_method=method, statics="coupled")
    assert np.mean(result.ok) > 0.5
    load = float(np.linalg.norm(reference.platform_pose(robot, poses[0]).load[:3]))
    for p in np.flatnonzero(result.ok):
        residual, lengths = reference.wrench_residual(robot, poses[p], result.horizontal_tension[p])
        assert residual <= 1e-6 * (1.0 + load), (poses[p], residual)
        assert_allclose(result.cable_length[p], lengths, rtol=0, atol=1e-9)
        assert result.residual_force[p] <= 1e-9 * (1.0 + load)
        assert result.residual_moment[p] <= 1e-9 * (1.0 + load)


def test_coupled_optimum_is_the_references() -> None:
    robot = presets.cogiro()
    poses = cogiro_poses(1, seed=5)
    for method in ("min_norm", "lp"):
        result = inverse_kinematics(robot, poses, tension_method=method, statics="coupled")
        for p in np.flatnonzero(result.ok):
            expected = reference.coupled_tensions(
                robot, poses[p], method, result.horizontal_tension[p] * 1.05
            )
            assert expected is not None
            ours = result.tension_effector[p]
            # SLSQP with difference gradients reaches the optimum to about 1e-5 of the tensions:
            # the core must be at least as good, and the same point within that.
            if method == "min_norm":
                assert ours @ ours <= expected @ expected * (1.0 + 1e-9)
                assert_allclose(ours, expected, rtol=1e-4, atol=0)
            else:
                assert np.sum(ours) <= np.sum(expected) * (1.0 + 1e-9)


def test_decoupled_reports_its_residual_moment() -> None:
    robot = presets.cogiro()
    result = inverse_kinematics(robot, cogiro_poses(5, seed=6), statics="decoupled")
    assert np.all(result.residual_moment[result.ok] > 0)
    straight = inverse_kinematics(robot, cogiro_poses(5, seed=6), cable_model="straight")
    assert np.all(straight.residual_moment[straight.ok] < 1e-9)


def test_results_carry_six_number_poses() -> None:
    robot = presets.cogiro()
    result = inverse_kinematics(robot, [[0.0, 0.0, 2.0], [0.5, 0.5, 2.0]])
    assert result.poses.shape == (2, 6)
    assert_allclose(result.poses[:, 3:], 0.0, atol=0)
    assert "residual_moment" in IK_COLUMNS
    assert result.to_columns(("status", *IK_COLUMNS))["residual_moment"][0] is not None


def test_unsolvable_poses_are_statuses() -> None:
    robot = presets.cogiro()
    poses = np.array(
        [
            [0.0, 0.0, 2.0, 0.0, 0.0, 0.0],
            [np.nan, 0.0, 2.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, 0.0, np.inf, 0.0],
            [0.0, 0.0, 9.0, 0.0, 0.0, 0.0],  # above the anchors
            [0.0, 12.0, 2.0, 0.0, 0.0, 0.0],  # beyond the frame: every cable pulls to -y
            [-7.175 - 0.503, -5.244 + 0.493, 5.462, 0.0, 0.0, 0.0],  # B_1 on A_1
        ]
    )
    for statics in STATICS:
        for method in METHODS:
            result = inverse_kinematics(robot, poses, tension_method=method, statics=statics)
            assert result.status[0] == "ok"
            assert result.status[1] == result.status[2] == result.status[5] == "invalid"
            assert result.status[3] in ("infeasible", "invalid")
            assert result.status[4] != "ok"
            assert np.all(np.isnan(result.cable_length[1:]))
            assert np.all(np.isnan(result.residual_moment[1:]))


def test_point_mass_robot_has_zero_moment_residual() -> None:
    result = inverse_kinematics(presets.paper(), [[0.0, 0.0, 1.0], [0.0, 0.0, 9.0]])
    assert result.residual_moment[0] == 0.0
    assert np.isnan(result.residual_moment[1])


def _point_platform(robot: Robot) -> Robot:
    return robot.with_changes(platform=Platform(attachments=np.zeros((robot.n_cables, 3))))


@pytest.mark.parametrize(
    "robot",
    [
        presets.paper(),
        presets.paper_elastic(),
        Robot.from_dict({**presets.cogiro().to_dict(), "platform": None}),
    ],
    ids=["paper", "paper-elastic", "cogiro-anchors"],
)
def test_a_point_platform_gives_the_point_mass_answers(robot: Robot) -> None:
    platform = _point_platform(robot)
    rng = np.random.default_rng(7)
    if robot.n_cables == 4:
        positions = rng.uniform([-3.0, -3.0, 0.5], [3.0, 3.0, 2.5], size=(12, 3))
    else:
        positions = rng.uniform([-4.0, -3.0, 0.5], [4.0, 3.0, 3.0], size=(6, 3))
    angles = rng.uniform(-1.0, 1.0, size=positions.shape)
    for model, statics in (
        ("straight", "decoupled"),
        ("catenary", "decoupled"),
        ("catenary", "coupled"),
    ):
        for method in METHODS:
            expected = inverse_kinematics(
                robot, positions, cable_model=model, tension_method=method, statics=statics
            )
            got = inverse_kinematics(
                platform,
                np.concatenate([positions, angles], axis=1),
                cable_model=model,
                tension_method=method,
                statics=statics,
            )
            where = (model, statics, method)
            assert got.status.tolist() == expected.status.tolist(), where
            assert_allclose(got.poses[:, :3], positions, atol=0)
            for name in IK_CABLE_COLUMNS:
                assert_allclose(
                    getattr(got, name),
                    getattr(expected, name),
                    rtol=1e-9,
                    atol=1e-9,
                    err_msg=f"{where} {name}",
                )
            assert_allclose(got.residual_force, expected.residual_force, rtol=0, atol=1e-8)
            assert_allclose(got.residual_moment, expected.residual_moment, rtol=0, atol=0)


def test_cable_curves_run_from_the_attachments_to_the_anchors() -> None:
    robot = presets.cogiro()
    poses = cogiro_poses(3, seed=8)
    result = inverse_kinematics(robot, poses, statics="coupled")
    curves = cable_curves(robot, result, n_points=20)
    assert curves.shape == (3, 8, 20, 3)
    assert_allclose(curves[:, :, 0], attachment_points(robot, poses), rtol=0, atol=1e-9)
    assert_allclose(curves[:, :, -1], np.broadcast_to(robot.anchors, (3, 8, 3)), atol=1e-6)
    # The cables sag: every inner point lies below the chord at its horizontal distance.
    start, end = curves[:, :, :1], curves[:, :, -1:]
    span = np.linalg.norm((end - start)[..., :2], axis=-1)
    along = np.linalg.norm((curves - start)[..., :2], axis=-1) / span
    chord_height = start[..., 2] + along * (end - start)[..., 2]
    assert np.all(curves[:, :, 1:-1, 2] < chord_height[:, :, 1:-1])
