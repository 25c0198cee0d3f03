"""Sag surrogates of platform robots: ANFIS on the pose's varied inputs, a 6-input partition."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.anfis import ANFIS
from cdpr.statics import inverse_kinematics
from cdpr.surrogate import fit_surrogate, model_inputs, predict_sag
from cdpr.workspace import sample_workspace


@pytest.fixture(scope="module")
def data():
    robot = presets.cogiro()
    box = ((-0.1, -0.1, 0.0), (0.1, 0.1, 0.0))  # roll and pitch vary, yaw held at zero
    train = sample_workspace(robot, 2000, seed=1, orientation_box=box)
    check = sample_workspace(robot, 100, seed=2, orientation_box=box)
    return robot, train, check


def test_fits_on_the_varied_angles(data) -> None:
    robot, train, check = data
    model = fit_surrogate(
        robot,
        train.points,
        train.ik.sag_length,
        check.points,
        check.ik.sag_length,
        target="sag",
        epochs=3,
    )
    assert model.input_columns_ == (0, 1, 2, 3, 4)
    assert model.n_rules_ == 27 * 2 * 2  # 3 per position, 2 per angle
    prediction = predict_sag(model, check.ik, robot=robot)
    error = prediction.sag - check.ik.sag_length
    assert np.all(np.isfinite(error))
    # better than predicting the mean sag of the training data
    baseline = check.ik.sag_length - train.ik.sag_length.mean(axis=0)
    assert np.sqrt(np.mean(error**2)) < np.sqrt(np.mean(baseline**2))
    # the inputs are the pose's columns, and they survive a round trip and name the .fis inputs
    again = ANFIS.from_dict(model.to_dict())
    assert again.input_columns_ == (0, 1, 2, 3, 4)
    assert_allclose(
        again.predict(model_inputs(again, check.points)),
        model.predict(model_inputs(model, check.points)),
        rtol=0,
        atol=0,
    )
    text = model.to_fis()[0]
    assert "Name='roll'" in text and "Name='pitch'" in text and "Name='yaw'" not in text


def test_horizontal_force_target_refused_for_poses(data) -> None:
    robot, train, _ = data
    with pytest.raises(ValueError, match="`target`"):
        fit_surrogate(robot, train.points, train.ik.sag_length, epochs=1)


def test_point_mass_inputs_unchanged() -> None:
    robot = presets.paper()
    ik = inverse_kinematics(robot, [[0.0, 0.0, 1.0], [1.0, 1.0, 2.0]])
    assert model_inputs(ANFIS(), ik.poses).shape == (2, 3)
