"""Workspace feasibility and sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cdpr import presets
from cdpr.statics import inverse_kinematics
from cdpr.tension import TENSION_METHODS, distribute
from cdpr.workspace import grid_points, is_feasible, sample_workspace
from tests.cdpr import reference as ref

SAMPLINGS = ("uniform", "grid", "sobol")


def inside(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.all((points >= low - 1e-12) & (points <= high + 1e-12), axis=1)


# -- sample_workspace --------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["paper", "paper-elastic"])
@pytest.mark.parametrize("sampling", SAMPLINGS)
@pytest.mark.parametrize("n", [1, 7, 64])
def test_sample_returns_exactly_n_feasible_points_in_the_box(
    preset: str, sampling: str, n: int
) -> None:
    robot = presets.get(preset)
    sample = sample_workspace(robot, n, sampling=sampling, seed=42)
    low, high = robot.workspace_box  # type: ignore[misc]
    assert sample.points.shape == (n, 3)
    assert sample.points.dtype == np.float64
    assert np.all(np.isfinite(sample.points))
    assert np.all(inside(sample.points, low, high))
    assert sample.ik.status.tolist() == ["ok"] * n
    assert_allclose(sample.ik.poses, sample.points, rtol=0, atol=0)
    assert sample.ik.cable_length.shape == (n, 4)
    assert isinstance(sample.n_candidates, int | np.integer)
    assert sample.n_candidates >= n
    # the IK rows are what inverse_kinematics says for those points
    again = inverse_kinematics(robot, sample.points)
    assert_allclose(sample.ik.cable_length, again.cable_length, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_sampled_points_are_feasible_by_the_reference(sampling: str) -> None:
    robot = presets.paper()
    sample = sample_workspace(robot, 40, sampling=sampling, seed=3)
    for point in sample.points:
        expected = ref.reference_tension(robot, point, "lp")
        assert expected.status == "ok" or expected.ambiguous, point.tolist()


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_sample_is_deterministic_for_a_seed(sampling: str) -> None:
    robot = presets.paper()
    a = sample_workspace(robot, 50, sampling=sampling, seed=7)
    b = sample_workspace(robot, 50, sampling=sampling, seed=7)
    assert_array_equal(a.points, b.points)
    assert_array_equal(a.ik.cable_length, b.ik.cable_length)
    assert a.n_candidates == b.n_candidates


@pytest.mark.parametrize("sampling", ["uniform", "sobol"])
def test_different_seeds_give_different_samples(sampling: str) -> None:
    robot = presets.paper()
    a = sample_workspace(robot, 20, sampling=sampling, seed=1)
    b = sample_workspace(robot, 20, sampling=sampling, seed=2)
    assert not np.allclose(a.points, b.points)


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_sample_respects_an_explicit_box(sampling: str) -> None:
    robot = presets.paper()
    low, high = np.array([-1.0, 0.5, 0.4]), np.array([0.5, 2.0, 1.5])
    sample = sample_workspace(robot, 30, box=(low, high), sampling=sampling, seed=0)
    assert sample.points.shape == (30, 3)
    assert np.all(inside(sample.points, low, high))
    assert sample.ik.status.tolist() == ["ok"] * 30


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_sample_in_a_partly_infeasible_box(sampling: str) -> None:
    # the full frame, up to just under the anchors: many candidates are infeasible
    robot = presets.paper()
    low, high = np.array([-3.9, -3.9, 0.0]), np.array([3.9, 3.9, 3.9])
    sample = sample_workspace(robot, 25, box=(low, high), sampling=sampling, seed=5)
    assert sample.points.shape == (25, 3)
    assert sample.ik.status.tolist() == ["ok"] * 25
    assert np.all(inside(sample.points, low, high))
    assert sample.n_candidates > 25
    assert np.all(is_feasible(robot, sample.points, cable_model="catenary"))


@pytest.mark.parametrize("method", TENSION_METHODS)
def test_sample_with_coupled_statics(method: str) -> None:
    robot = presets.paper()
    sample = sample_workspace(
        robot, 6, sampling="sobol", seed=11, tension_method=method, statics="coupled"
    )
    assert sample.ik.status.tolist() == ["ok"] * 6
    tolerance = 1e-9 * (1 + np.linalg.norm(robot.wrench))
    assert np.all(sample.ik.residual_force <= tolerance)


def test_sample_straight_model_and_uniform_mean() -> None:
    robot = presets.paper()
    sample = sample_workspace(robot, 400, sampling="uniform", seed=9, cable_model="straight")
    assert_allclose(sample.ik.cable_length, sample.ik.chord_length, rtol=0, atol=0)
    # the paper's box is almost entirely feasible: a uniform sample is centred on it
    assert_allclose(sample.points[:, :2].mean(axis=0), [0.0, 0.0], rtol=0, atol=0.35)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"n": 0}, "n"),
        ({"n": -3}, "n"),
        ({"sampling": "halton"}, "sampling"),
        ({"cable_model": "rope"}, "cable_model"),
        ({"tension_method": "x"}, "tension_method"),
        ({"statics": "x"}, "statics"),
        ({"box": ((0, 0, 1), (0, 1, 2))}, "box"),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(kwargs: dict[str, object], name: str) -> None:
    arguments: dict[str, object] = {"n": 5, "seed": 0}
    arguments.update(kwargs)
    n = arguments.pop("n")
    with pytest.raises(ValueError, match=name):
        sample_workspace(presets.paper(), n, **arguments)  # type: ignore[arg-type]


def test_robot_without_box_needs_one() -> None:
    robot = presets.paper().with_changes(workspace_box=None)
    with pytest.raises(ValueError, match="box"):
        sample_workspace(robot, 5, seed=0)
    sample = sample_workspace(robot, 5, seed=0, box=((-1, -1, 0.5), (1, 1, 1.5)))
    assert sample.points.shape == (5, 3)


# -- grid_points -------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(2, 2, 2), (3, 4, 5), (1, 1, 1), (5, 1, 3)])
def test_grid_points(shape: tuple[int, int, int]) -> None:
    low, high = np.array([-1.0, -2.0, 0.5]), np.array([1.0, 2.0, 3.0])
    points = grid_points((low, high), shape)
    assert points.shape == (math.prod(shape), 3)
    assert np.all(inside(points, low, high))
    assert len(np.unique(points, axis=0)) == math.prod(shape)
    for axis in range(3):
        values = np.unique(points[:, axis])
        assert len(values) == shape[axis]
        if shape[axis] > 1:
            assert_allclose(
                values, np.linspace(low[axis], high[axis], shape[axis]), rtol=0, atol=1e-12
            )


# -- is_feasible -------------------------------------------------------------------------------
@pytest.mark.parametrize("method", TENSION_METHODS)
def test_is_feasible_matches_distribute(method: str) -> None:
    robot = presets.paper()
    points = grid_points(((-3.9, -3.9, 0.0), (3.9, 3.9, 3.95)), (7, 7, 6))
    feasible = is_feasible(robot, points, cable_model="straight", tension_method=method)
    assert feasible.shape == (len(points),)
    assert feasible.dtype == np.bool_
    assert_array_equal(feasible, distribute(robot, points, method=method).status == "ok")
    assert 0 < feasible.sum() < len(points)


@pytest.mark.parametrize("statics", ["decoupled", "coupled"])
def test_is_feasible_with_catenary_matches_inverse_kinematics(statics: str) -> None:
    robot = presets.paper()
    points = grid_points(((-3.9, -3.9, 0.0), (3.9, 3.9, 3.95)), (5, 5, 4))
    feasible = is_feasible(robot, points, cable_model="catenary", statics=statics)
    ik = inverse_kinematics(robot, points, statics=statics)
    assert_array_equal(feasible, ik.status == "ok")


def test_is_feasible_of_bad_points_is_false() -> None:
    robot = presets.paper()
    feasible = is_feasible(robot, [[math.nan, 0, 1], [4.0, 4.0, 4.0], [0.0, 0.0, 1.0]])
    assert feasible.tolist() == [False, False, True]
    assert is_feasible(robot, [0.0, 0.0, 1.0]).shape == (1,)
