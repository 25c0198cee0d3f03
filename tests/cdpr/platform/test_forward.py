"""Forward kinematics of platform robots against the coupled IK and an independent fsolve."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.forward import forward_kinematics
from cdpr.platform.forward import PLATFORM_FK_FIELDS, platform_forward_kinematics
from cdpr.platform.pose import orientation_error, rotation_matrices
from cdpr.robot import Cable, Platform
from cdpr.statics import inverse_kinematics
from tests.cdpr.platform.reference_forward import Equations
from tests.cdpr.platform.reference_forward import forward as reference_forward

ROBOTS = {
    "cogiro": presets.cogiro,  # elastic, as its robot file gives it
    "cogiro-inextensible": lambda: presets.cogiro().with_changes(cable=Cable(linear_density=0.023)),
    "cogiro-heavy-rope": lambda: presets.cogiro().with_changes(
        cable=Cable(linear_density=0.2, axial_stiffness=5e6)
    ),
}


def _poses(robot, n: int, angle: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low, high = robot.workspace_box
    return np.concatenate(
        [low + (high - low) * rng.random((n, 3)), rng.uniform(-angle, angle, (n, 3))], axis=1
    )


def _errors(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    position = np.linalg.norm(a[:, :3] - b[:, :3], axis=1)
    return position, orientation_error(rotation_matrices(a[:, 3:]), rotation_matrices(b[:, 3:]))


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("method", ["lp", "min_norm"])
def test_recovers_coupled_ik_poses(name: str, method: str) -> None:
    robot = ROBOTS[name]()
    poses = _poses(robot, 20 if name.endswith("heavy-rope") else 200, 0.3, seed=11)
    ik = inverse_kinematics(
        robot, poses, cable_model="catenary", statics="coupled", tension_method=method
    )
    assert ik.ok.sum() > 0.8 * len(poses)
    fk = forward_kinematics(robot, ik.cable_length[ik.ok])
    assert np.all(fk.status == "ok")
    position, angle = _errors(fk.poses, poses[ik.ok])
    assert position.max() <= 1e-8
    assert angle.max() <= 1e-8
    # the cable forces are the IK's, and the equilibrium holds in force and moment
    assert_allclose(fk.horizontal_tension, ik.horizontal_tension[ik.ok], rtol=1e-6, atol=1e-6)
    load = 1.0 + robot.end_effector_mass * robot.gravity
    assert np.all(fk.residual_force <= 1e-8 * load)
    assert np.all(fk.residual_moment <= 1e-8 * load)
    assert np.all(np.abs(fk.poses[:, 3:]) <= np.pi)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_solves_the_independent_equations(name: str) -> None:
    """Lengths of the decoupled statics (not an equilibrium of their own pose): the vectorised
    answer is a root of the reference's own 6 + 2m equations, and on the preset's cables a
    per-pose fsolve from its own straight start lands on the same pose. (With the heavy rope
    fsolve, from there or from the commanded pose, also finds equilibria half a metre away with
    the platform turned: the equilibrium of a platform need not be unique.)"""
    robot = ROBOTS[name]()
    poses = _poses(robot, 12, 0.3, seed=3)
    ik = inverse_kinematics(robot, poses, cable_model="catenary", statics="decoupled")
    lengths = ik.cable_length[ik.ok]
    fk = forward_kinematics(robot, lengths)
    assert np.all(fk.ok)
    for j in range(lengths.shape[0]):
        equations = Equations(robot, lengths[j])
        x = equations.pack(fk.poses[j], fk.horizontal_tension[j], fk.vertical_force[j])
        assert np.abs(equations(x)).max() <= 1e-12
    # the decoupled lengths put the platform elsewhere than commanded (sag ignored in V)
    assert _errors(fk.poses, poses[ik.ok])[0].max() > 1e-6
    if name.endswith("heavy-rope"):
        return
    reference = [reference_forward(robot, row) for row in lengths]
    assert all(converged for _, converged in reference)
    position, angle = _errors(np.array([pose for pose, _ in reference]), fk.poses)
    assert position.max() <= 1e-8
    assert angle.max() <= 1e-8


def test_angles_wrapped_and_initial_poses() -> None:
    robot = presets.cogiro()
    pose = np.array([[0.5, -0.3, 2.0, 0.1, -0.2, np.pi - 1e-3], [0.0, 0.0, 1.5, 0.0, 0.0, -3.0]])
    ik = inverse_kinematics(robot, pose, cable_model="catenary", statics="coupled")
    if not np.all(ik.ok):
        pytest.skip("the turned poses are outside this robot's workspace")
    fk = forward_kinematics(robot, ik.cable_length, initial_poses=pose)
    assert np.all(fk.ok)
    assert np.all((fk.poses[:, 3:] > -np.pi) & (fk.poses[:, 3:] <= np.pi))
    assert _errors(fk.poses, pose)[1].max() <= 1e-8


def test_statuses() -> None:
    robot = ROBOTS["cogiro-inextensible"]()
    ik = inverse_kinematics(robot, _poses(robot, 3, 0.1, seed=1), statics="coupled")
    lengths = ik.cable_length.copy()
    lengths[0, 2] = np.nan
    lengths[1] *= 0.3  # far too short for the cables to meet
    fk = forward_kinematics(robot, lengths)
    assert fk.status.tolist() == ["invalid", "unreachable", "ok"]
    assert np.all(np.isnan(fk.poses[:2]))
    assert fk.poses.shape == (3, 6)
    assert set(fk.to_columns()) == set(PLATFORM_FK_FIELDS)
    assert "residual_moment" in fk.to_columns()


def test_point_platform_gives_the_point_mass() -> None:
    robot = presets.paper()
    point = robot.with_changes(platform=Platform(attachments=np.zeros((4, 3))))
    P = np.array([[0.5, 0.2, 1.0], [1.0, -1.0, 2.0], [-2.0, 2.5, 0.5]])
    lengths = inverse_kinematics(robot, P, statics="coupled").cable_length
    a, b = forward_kinematics(robot, lengths), forward_kinematics(point, lengths)
    assert_allclose(b.poses[:, :3], a.poses, rtol=0, atol=1e-12)
    assert_allclose(b.poses[:, 3:], 0.0, rtol=0, atol=0)
    assert_allclose(b.horizontal_tension, a.horizontal_tension, rtol=1e-12, atol=0)


@pytest.mark.parametrize("elastic", [False, True])
def test_straight_cables(elastic: bool) -> None:
    cable = Cable(linear_density=0.0, axial_stiffness=2e5 if elastic else None)
    robot = presets.cogiro().with_changes(cable=cable)
    poses = _poses(robot, 40, 0.2, seed=4)
    ik = inverse_kinematics(robot, poses, cable_model="straight")
    # the straight IK pays out the chords; stretched cables that hold the pose are shorter
    lengths = ik.chord_length[ik.ok] / (1.0 + ik.tension_anchor[ik.ok] * robot.inverse_stiffness)
    fk = forward_kinematics(robot, lengths, cable_model="straight")
    # elastic: Newton on the pose alone leaves a row whose cable at 10 N goes slack and taut
    # by turns not_converged (1 of 40 here)
    assert fk.ok.mean() >= (0.95 if elastic else 1.0)
    position, angle = _errors(fk.poses[fk.ok], poses[ik.ok][fk.ok])
    assert position.max() <= 1e-8
    assert angle.max() <= 1e-8
    load = 1.0 + robot.end_effector_mass * robot.gravity
    assert np.all(fk.residual_moment[fk.ok] <= 1e-8 * load)
    if elastic:  # the tensions that hold it are the IK's, within rounding of the stretch
        assert_allclose(
            fk.tension_anchor[fk.ok], ik.tension_anchor[ik.ok][fk.ok], rtol=1e-5, atol=1e-6
        )


def test_bad_input_names_the_field() -> None:
    robot = presets.cogiro()
    with pytest.raises(ValueError, match="cable_lengths"):
        forward_kinematics(robot, np.ones(3))
    with pytest.raises(ValueError, match="initial_poses"):
        forward_kinematics(robot, np.full(8, 6.0), initial_poses=np.zeros(5))
    with pytest.raises(ValueError, match="platform"):
        platform_forward_kinematics(presets.paper(), np.full(4, 5.0))
