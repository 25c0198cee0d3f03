"""Trajectories of platform robots: 6-number nodes, positions linear, orientations slerped."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp

from cdpr import presets
from cdpr.platform.pose import orientation_error, rotation_matrices
from cdpr.trajectory import evaluate, explicit, waypoints

CORNERS = np.array(
    [
        [0.0, 0.0, 1.5, 0.0, 0.0, 0.0],
        [2.0, 1.0, 2.0, 0.1, -0.1, 0.3],
        [-1.0, 2.0, 1.0, -0.1, 0.05, -3.0],  # yaw across +-pi on the way back
        [-1.0, -2.0, 1.0, 0.0, 0.0, 3.0],
    ]
)


def test_waypoints_slerp_orientation() -> None:
    path = waypoints(CORNERS, nodes_per_segment=7)
    assert path.nodes.shape == (3 * 7 + 1, 6)
    assert_allclose(path.nodes[::7], CORNERS, rtol=0, atol=0)
    for i in range(3):
        rows = path.nodes[i * 7 : i * 7 + 8]
        fraction = np.arange(8) / 7
        # positions: straight between the waypoints
        expected = CORNERS[i, :3] + fraction[:, None] * (CORNERS[i + 1, :3] - CORNERS[i, :3])
        assert_allclose(rows[:, :3], expected, rtol=0, atol=1e-12)
        # orientations: scipy's Slerp between the two waypoints, compared as rotations
        slerp = Slerp([0.0, 1.0], Rotation.from_euler("xyz", CORNERS[i : i + 2, 3:]))
        angle = orientation_error(slerp(fraction).as_matrix(), rotation_matrices(rows[:, 3:]))
        assert angle.max() <= 1e-12
    assert np.all((path.nodes[:, 3:] > -np.pi) & (path.nodes[:, 3:] <= np.pi))
    # the arc length is the position's
    assert path.arc_length[-1] == pytest.approx(
        np.sum(np.linalg.norm(np.diff(CORNERS[:, :3], axis=0), axis=1)), rel=1e-12
    )


def test_step_and_explicit_nodes() -> None:
    path = waypoints(CORNERS[:2], step=0.25)
    assert path.nodes.shape[1] == 6
    assert np.all(np.linalg.norm(np.diff(path.nodes[:, :3], axis=0), axis=1) <= 0.25 + 1e-12)
    assert explicit(CORNERS).nodes.shape == (4, 6)
    with pytest.raises(ValueError, match="`points`"):
        waypoints(np.zeros((3, 4)), step=0.1)
    with pytest.raises(ValueError, match="`nodes`"):
        explicit(np.zeros((2, 5)))


def test_evaluate_a_platform_path() -> None:
    robot = presets.cogiro()
    path = waypoints(CORNERS[:2], nodes_per_segment=10)
    result = evaluate(robot, path, position_error=("straight", "coupled"))
    assert result.in_workspace.all()
    assert result.ik.poses.shape == (11, 6)
    assert np.nanmax(result.position_error["coupled"]) <= 1e-8
    assert np.nanmax(result.positioning.orientation_error["coupled"]) <= 1e-8
    assert result.summary["position_error"]["straight"]["orientation_max"] > 0
