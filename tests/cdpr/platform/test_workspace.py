"""Workspace, sampling and positioning error of platform robots, with orientation."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr import presets
from cdpr.positioning import positioning_error, workspace_map
from cdpr.statics import inverse_kinematics
from cdpr.workspace import is_feasible, probe_grid, sample_workspace

TILT = np.array([0.05, -0.1, 0.2])
ANGLES = ((-0.1, -0.1, -0.2), (0.1, 0.1, 0.2))


@pytest.fixture(scope="module")
def cogiro():
    return presets.cogiro()


def test_constant_orientation_feasibility(cogiro) -> None:
    rng = np.random.default_rng(0)
    low, high = cogiro.workspace_box
    points = low + (high - low) * rng.random((200, 3))
    turned = is_feasible(cogiro, points, orientation=TILT)
    poses = np.concatenate([points, np.broadcast_to(TILT, (200, 3))], axis=1)
    assert np.array_equal(turned, inverse_kinematics(cogiro, poses).ok)
    assert np.array_equal(is_feasible(cogiro, points), inverse_kinematics(cogiro, points).ok)
    # a strong tilt changes which points are feasible
    assert not np.array_equal(is_feasible(cogiro, points, orientation=(0.6, 0.0, 0.0)), turned)
    assert probe_grid(cogiro, 10, orientation=TILT).feasible > 0


def test_orientation_needs_a_platform() -> None:
    paper = presets.paper()
    with pytest.raises(ValueError, match="`orientation`"):
        is_feasible(paper, [[0.0, 0.0, 1.0]], orientation=TILT)
    with pytest.raises(ValueError, match="`orientation_box`"):
        sample_workspace(paper, 5, orientation_box=ANGLES)
    with pytest.raises(ValueError, match="`orientation`"):
        is_feasible(presets.cogiro(), [[0.0, 0.0, 1.0]], orientation=(0.0, 1.0))
    with pytest.raises(ValueError, match="`orientation_box`"):
        sample_workspace(presets.cogiro(), 5, orientation_box=((0, 0, 1), (0, 0, 0)))
    with pytest.raises(ValueError, match="`points`"):
        is_feasible(presets.cogiro(), np.zeros((2, 6)), orientation=TILT)


@pytest.mark.parametrize("sampling", ["uniform", "sobol"])
def test_sampling_over_an_orientation_box(cogiro, sampling: str) -> None:
    sample = sample_workspace(cogiro, 60, sampling=sampling, seed=3, orientation_box=ANGLES)
    assert sample.points.shape == (60, 6)
    assert np.all(sample.ik.ok)
    angles = sample.points[:, 3:]
    assert np.all((angles >= np.array(ANGLES[0])) & (angles <= np.array(ANGLES[1])))
    assert np.all(np.ptp(angles, axis=0) > 0.05)  # every angle varies
    again = sample_workspace(cogiro, 60, sampling=sampling, seed=3, orientation_box=ANGLES)
    assert np.array_equal(again.points, sample.points)


def test_sampling_default_and_held_orientation(cogiro) -> None:
    plain = sample_workspace(cogiro, 20, seed=1)
    assert np.all(plain.points[:, 3:] == 0.0)
    held = sample_workspace(cogiro, 20, sampling="grid", orientation_box=(TILT, TILT))
    assert np.all(held.points[:, 3:] == TILT)
    with pytest.raises(ValueError, match="`orientation_box`"):
        sample_workspace(cogiro, 20, sampling="grid", orientation_box=ANGLES)


def test_positioning_error_reports_position_and_orientation(cogiro) -> None:
    sample = sample_workspace(cogiro, 30, seed=5, orientation_box=ANGLES)
    result = positioning_error(cogiro, sample.points, ("straight", "decoupled", "coupled"))
    assert result.reached["coupled"].shape == (30, 6)
    assert np.nanmax(result.error["coupled"]) <= 1e-8
    assert np.nanmax(result.orientation_error["coupled"]) <= 1e-8
    for model in ("straight", "decoupled"):
        assert np.nanmax(result.error[model]) > 1e-5
        assert np.nanmax(result.orientation_error[model]) > 1e-6
    summary = result.summary()
    assert summary["straight"]["orientation_max"] == pytest.approx(
        np.nanmax(result.orientation_error["straight"]), rel=1e-12
    )
    assert "orientation_error" in result.to_columns()["decoupled"]


def test_point_mass_positioning_unchanged() -> None:
    paper = presets.paper()
    result = positioning_error(paper, [[0.5, 0.5, 1.0]], ("straight",))
    assert result.orientation_error == {}
    assert set(result.to_columns()["straight"]) == {
        "status",
        "position_error",
        "offset",
        "reached",
        "cable_length",
    }
    assert "orientation_max" not in result.summary()["straight"]


def test_constant_orientation_positioning_map(cogiro) -> None:
    grid = workspace_map(cogiro, ("straight",), shape=(3, 3, 2), orientation=TILT)
    assert grid.points.shape == (18, 6)
    assert np.all(grid.points[:, 3:] == TILT)
    assert grid.feasible.any()
    assert np.all(np.isfinite(grid.result.orientation_error["straight"][grid.feasible]))
