"""cdpr.statics.cable_curves: world points along the sagging cables."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.statics import cable_curves, inverse_kinematics

POSES = np.array([[1.0, 2.0, 0.5], [0.0, 0.0, 1.0], [-2.5, 1.5, 2.0], [9.0, 9.0, 9.0]])


def test_curves_run_from_effector_to_anchor_in_the_vertical_plane() -> None:
    robot = presets.paper()
    ik = inverse_kinematics(robot, POSES)
    curves = cable_curves(robot, ik, 201)
    assert curves.shape == (4, 4, 201, 3)
    ok = ik.ok
    assert ok.tolist() == [True, True, True, False]
    assert np.all(np.isnan(curves[~ok]))
    assert_allclose(
        curves[ok][:, :, 0], np.broadcast_to(POSES[ok][:, None, :], (3, 4, 3)), rtol=0, atol=1e-9
    )
    assert_allclose(
        curves[ok][:, :, -1], np.broadcast_to(robot.anchors, (3, 4, 3)), rtol=0, atol=1e-9
    )
    # every point lies in the vertical plane through P and the anchor
    for p, pose in enumerate(POSES[ok]):
        for i, anchor in enumerate(robot.anchors):
            normal = np.cross(anchor - pose, [0.0, 0.0, 1.0])
            normal /= np.linalg.norm(normal)
            assert_allclose((curves[p, i] - pose) @ normal, 0.0, rtol=0, atol=1e-9)


def test_deepest_point_matches_max_deflection() -> None:
    robot = presets.paper()
    ik = inverse_kinematics(robot, POSES[:3])
    curves = cable_curves(robot, ik, 4001)
    for p in range(3):
        for i, anchor in enumerate(robot.anchors):
            chord = anchor - POSES[p]
            unit = chord / np.linalg.norm(chord)
            offsets = curves[p, i] - POSES[p]
            distance = np.linalg.norm(offsets - np.outer(offsets @ unit, unit), axis=1)
            # dense sampling finds the maximum to second order in the spacing
            assert_allclose(distance.max(), ik.max_deflection[p, i], rtol=1e-5, atol=1e-9)
            # the cable sags below its chord
            assert np.all(offsets[:, 2] <= (offsets @ unit) * unit[2] + 1e-12)


def test_straight_model_curves_are_chords() -> None:
    robot = presets.paper()
    ik = inverse_kinematics(robot, POSES[:2], cable_model="straight")
    curves = cable_curves(robot, ik, 5)
    expected = POSES[:2, None, None, :] + np.linspace(0, 1, 5)[None, None, :, None] * (
        robot.anchors[None, :, None, :] - POSES[:2, None, None, :]
    )
    assert_allclose(curves, expected, rtol=0, atol=1e-12)
