"""The predicted-sag columns (cdpr.surrogate) and the one IK column serialiser (to_columns)."""

from __future__ import annotations

import json
import math

import numpy as np
import orjson
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cdpr import presets
from cdpr.statics import IK_COLUMNS, IK_FIELDS, inverse_kinematics
from cdpr.surrogate import predict_sag
from cdpr.trajectory import ellipse, evaluate

POSES = np.array([[0.0, 0.0, 1.0], [math.nan, 0.0, 1.0], [3.9, 3.9, 0.05], [0.5, 0.5, 2.0]])


class Linear:
    """Sag proportional to the height, per cable."""

    def __init__(self, outputs: int = 4) -> None:
        self.outputs = outputs

    def predict(self, X: np.ndarray) -> np.ndarray:
        z = np.asarray(X, dtype=np.float64)[:, 2:3]
        out = 1e-3 * z * np.arange(1, self.outputs + 1)
        return out[:, 0] if self.outputs == 1 else out


def test_predicted_sag_is_masked_by_status_and_the_length_is_the_exact_chord_plus_it() -> None:
    result = inverse_kinematics(presets.paper(), POSES)
    assert result.status.tolist() == ["ok", "invalid", "infeasible", "ok"]
    predicted = predict_sag(Linear(), result)
    raw = Linear().predict(np.nan_to_num(POSES))
    assert_allclose(predicted.sag[result.ok], raw[result.ok], rtol=0, atol=0)
    assert np.all(np.isnan(predicted.sag[~result.ok]))
    assert_allclose(predicted.cable_length, result.chord_length + predicted.sag, rtol=0, atol=0)
    # A perfect surrogate predicts the exact cable length.
    exact = predict_sag(type("Exact", (), {"predict": lambda self, X: result.sag_length})(), result)
    assert_allclose(
        exact.cable_length[result.ok], result.cable_length[result.ok], rtol=1e-15, atol=1e-12
    )


def test_a_surrogate_of_the_wrong_shape_is_a_value_error_naming_it() -> None:
    result = inverse_kinematics(presets.paper(), POSES)
    with pytest.raises(ValueError, match=r"`surrogate` predicts shape \(4, 3\), expected \(4, 4\)"):
        predict_sag(Linear(3), result)
    with pytest.raises(ValueError, match="surrogate"):
        predict_sag(Linear(1), result)  # (n,) is one cable


def test_the_trajectory_evaluation_uses_the_same_columns() -> None:
    robot = presets.paper()
    path = ellipse(nodes=24)
    run = evaluate(robot, path, surrogate=Linear())
    predicted = predict_sag(Linear(), run.ik)
    assert run.sag_predicted is not None and run.cable_length_predicted is not None
    assert_array_equal(run.sag_predicted, predicted.sag)
    assert_array_equal(run.cable_length_predicted, predicted.cable_length)
    assert_array_equal(run.error, predicted.sag - run.ik.sag_length)


def test_to_columns_as_arrays_is_the_same_json_as_the_lists() -> None:
    result = inverse_kinematics(presets.paper(), POSES)
    lists = result.to_columns()
    arrays = result.to_columns(as_lists=False)
    assert list(lists) == list(arrays) == list(IK_FIELDS)
    assert arrays["status"] == ["ok", "invalid", "infeasible", "ok"]
    for name in IK_COLUMNS:
        assert arrays[name].dtype == np.float64 and arrays[name].flags.c_contiguous, name
    as_json = orjson.dumps(arrays, option=orjson.OPT_SERIALIZE_NUMPY)
    assert json.loads(as_json) == json.loads(json.dumps(lists, allow_nan=False))
    chosen = result.to_columns(("status", "residual_force", "cable_length"), as_lists=False)
    assert list(chosen) == ["status", "residual_force", "cable_length"]


class Offset:
    """The exact sag of the paper's robot minus 1 mm: negative where the sag is small."""

    def __init__(self, robot: object) -> None:
        self.robot = robot

    def predict(self, X: np.ndarray) -> np.ndarray:
        exact = inverse_kinematics(self.robot, np.asarray(X, dtype=np.float64))  # type: ignore[arg-type]
        return np.nan_to_num(exact.sag_length) - 1e-3


def test_a_negative_predicted_sag_of_an_inextensible_cable_is_clipped_at_zero() -> None:
    robot = presets.paper()
    poses = np.array([[1.0, 1.0, 1.0], [3.0, 3.0, 0.5], [0.0, 0.0, 2.5]])
    result = inverse_kinematics(robot, poses)
    raw = Offset(robot).predict(poses)
    assert np.any(raw < 0) and np.any(raw > 0)
    predicted = predict_sag(Offset(robot), result, robot=robot)
    assert np.all(predicted.sag >= 0)
    assert_array_equal(predicted.clipped, raw < 0)
    assert_allclose(predicted.sag[~predicted.clipped], raw[~predicted.clipped], rtol=0, atol=0)
    assert_allclose(predicted.cable_length, result.chord_length + predicted.sag, rtol=0, atol=0)
    # Without the robot nothing is clipped (a caller that cannot know the cables).
    assert np.any(predict_sag(Offset(robot), result).sag < 0)
    # Through a trajectory too.
    path = evaluate(robot, ellipse(nodes=12), surrogate=Offset(robot))
    assert path.sag_predicted is not None and np.nanmin(path.sag_predicted) >= 0


def test_an_elastic_cables_negative_sag_is_kept() -> None:
    robot = presets.get("paper-elastic")
    result = inverse_kinematics(robot, np.array([[1.0, 1.0, 1.0]]))
    predicted = predict_sag(Offset(robot), result, robot=robot)
    assert not predicted.clipped.any() and np.any(predicted.sag < 0)
    assert_allclose(
        predicted.sag, Offset(robot).predict(np.array([[1.0, 1.0, 1.0]])), rtol=0, atol=0
    )
