"""cdpr.positioning: the positioning error of each cable model, per pose and over the box."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from matplotlib.image import imread
from numpy.testing import assert_allclose

from cdpr import plots, presets
from cdpr.forward import forward_kinematics
from cdpr.positioning import (
    POSITION_MODELS,
    model_cable_lengths,
    positioning_error,
    workspace_map,
)
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.trajectory import ellipse, evaluate


class SagOf:
    """A 'surrogate' that predicts the sag of a given statics exactly."""

    def __init__(self, robot: Robot, statics: str) -> None:
        self.robot = robot
        self.statics = statics

    def predict(self, X):
        return inverse_kinematics(self.robot, X, statics=self.statics).sag_length


def paper_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([-3.0, -3.0, 0.4]) + rng.random((n, 3)) * np.array([6.0, 6.0, 2.4])


@pytest.fixture(scope="module")
def paper_errors():
    robot = presets.paper()
    poses = paper_poses(60, seed=1)
    return (
        robot,
        poses,
        positioning_error(robot, poses, POSITION_MODELS, surrogate=SagOf(robot, "decoupled")),
    )


def test_the_exact_model_puts_the_effector_on_target(paper_errors) -> None:
    _, _, result = paper_errors
    assert (result.status["coupled"] == "ok").all()
    assert np.max(result.error["coupled"]) <= 1e-9


def test_each_model_pays_out_its_own_lengths(paper_errors) -> None:
    robot, poses, result = paper_errors
    ik = inverse_kinematics(robot, poses, statics="decoupled")
    assert_allclose(result.cable_length["straight"], ik.chord_length, rtol=0, atol=0)
    assert_allclose(result.cable_length["decoupled"], ik.cable_length, rtol=0, atol=0)
    assert_allclose(
        result.cable_length["surrogate"], ik.chord_length + ik.sag_length, rtol=0, atol=1e-15
    )
    coupled = inverse_kinematics(robot, poses, statics="coupled")
    assert_allclose(result.cable_length["coupled"], coupled.cable_length, rtol=0, atol=0)


def test_the_error_is_where_forward_kinematics_puts_the_effector(paper_errors) -> None:
    robot, poses, result = paper_errors
    for model in result.models:
        fk = forward_kinematics(robot, result.cable_length[model])
        assert_allclose(result.reached[model], fk.poses, rtol=0, atol=1e-9)
        assert_allclose(result.offset[model], result.reached[model] - poses, rtol=0, atol=0)
        assert_allclose(
            result.error[model], np.linalg.norm(result.offset[model], axis=1), rtol=0, atol=0
        )
    # a surrogate that predicts the decoupled sag exactly costs what the decoupled statics costs
    assert_allclose(result.error["surrogate"], result.error["decoupled"], rtol=0, atol=1e-9)


def test_straight_chords_are_too_short_and_lift_the_effector(paper_errors) -> None:
    """A sagging cable needs more than its chord: paid out as chords, the four cables from the
    top of the frame pull the effector up; the decoupled statics' lengths err far less."""
    _, _, result = paper_errors
    assert np.all(result.offset["straight"][:, 2] > 0)
    assert np.all(result.error["decoupled"] < result.error["straight"])
    assert 1e-4 < np.median(result.error["straight"]) < 2e-2  # tenths of mm to cm


def test_rows_left_out_or_without_lengths_are_nan_with_a_status() -> None:
    robot = presets.paper()
    poses = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 3.99], [np.nan, 0.0, 1.0], [1.0, 0.5, 1.5]])
    result = positioning_error(
        robot, poses, ("straight", "decoupled"), where=[True, True, True, False]
    )
    assert result.status["decoupled"].tolist() == ["ok", "infeasible", "invalid", "skipped"]
    assert result.status["straight"].tolist() == ["ok", "ok", "invalid", "skipped"]
    assert np.all(np.isnan(result.error["decoupled"][1:]))
    assert np.isfinite(result.error["straight"][1])  # chords exist outside the workspace
    summary = result.summary()
    assert summary["decoupled"]["nodes"] == 1 and summary["decoupled"]["max_node"] == 0
    assert summary["straight"]["nodes"] == 2
    assert result.summary(where=[False, False, True, True])["straight"] == {
        "max": None,
        "rmse": None,
        "max_node": None,
        "nodes": 0,
    }


def test_summary_and_columns() -> None:
    robot = presets.paper()
    poses = paper_poses(7, seed=2)
    result = positioning_error(robot, poses, ("straight",))
    error = result.error["straight"]
    summary = result.summary()["straight"]
    assert summary["max"] == pytest.approx(float(error.max()), rel=1e-15)
    assert summary["rmse"] == pytest.approx(float(np.sqrt(np.mean(error**2))), rel=1e-12)
    assert summary["max_node"] == int(np.argmax(error))
    columns = json.loads(json.dumps(result.to_columns(), allow_nan=False))
    assert set(columns["straight"]) == {
        "status",
        "position_error",
        "offset",
        "reached",
        "cable_length",
    }
    assert len(columns["straight"]["offset"]) == 7 and len(columns["straight"]["offset"][0]) == 3


@pytest.mark.parametrize(
    ("models", "kwargs", "message"),
    [
        (("straight", "rigid"), {}, "models"),
        (("straight", "straight"), {}, "twice"),
        (("surrogate",), {}, "surrogate"),
    ],
)
def test_bad_models_name_the_argument(models, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        positioning_error(presets.paper(), [0.0, 0.0, 1.0], models, **kwargs)


def test_a_surrogate_of_the_wrong_shape_is_a_value_error() -> None:
    class Wrong:
        def predict(self, X):
            return np.zeros((len(X), 3))

    with pytest.raises(ValueError, match="surrogate"):
        model_cable_lengths(presets.paper(), [[0.0, 0.0, 1.0]], "surrogate", surrogate=Wrong())


def test_workspace_map_is_the_error_at_the_feasible_grid_nodes() -> None:
    robot = presets.paper()
    result = workspace_map(robot, ("straight", "decoupled"), shape=(5, 4, 3))
    assert result.points.shape == (60, 3) and result.grid("straight").shape == (5, 4, 3)
    feasible = inverse_kinematics(robot, result.points).ok
    np.testing.assert_array_equal(result.feasible, feasible)
    direct = positioning_error(robot, result.points[feasible], ("straight", "decoupled"))
    for model in ("straight", "decoupled"):
        values = result.grid(model).reshape(-1)
        assert np.all(np.isnan(values[~feasible]))
        assert_allclose(values[feasible], direct.error[model], rtol=0, atol=1e-12)
    assert result.summary()["decoupled"]["nodes"] == int(feasible.sum())
    columns = json.loads(json.dumps(result.to_columns(), allow_nan=False))
    assert columns["shape"] == [5, 4, 3] and len(columns["points"]) == 60
    assert columns["position_error"]["straight"][int(np.argmin(feasible))] is None
    with pytest.raises(ValueError, match="model"):
        result.grid("surrogate")


def _decode(png: bytes) -> np.ndarray:
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(io.BytesIO(png), format="png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert np.std(image[..., :3]) > 0.01  # not a blank canvas
    return image


def test_positioning_figures_render() -> None:
    robot = presets.paper()
    path = evaluate(robot, ellipse(nodes=60), position_error=("straight", "decoupled"))
    figure = plots.position_error_along_path(path)
    assert figure.axes[0].get_ylabel() == "positioning error (mm)"
    assert len(figure.axes[0].get_lines()) == 2
    _decode(plots.to_png(figure))
    result = workspace_map(robot, ("decoupled",), shape=(9, 9, 3))
    figure = plots.position_error_map(result, "decoupled", z=1.0)
    assert figure.axes[1].get_ylabel() == "positioning error (mm)"  # the colorbar
    assert "z = 1.60 m" in figure.axes[0].get_title()  # the layer nearest z = 1 m
    _decode(plots.to_png(figure))
    with pytest.raises(ValueError, match="position_error"):
        plots.position_error_along_path(evaluate(robot, ellipse(nodes=10)))
