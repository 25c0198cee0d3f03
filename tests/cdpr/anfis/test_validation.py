"""Hyper-parameters validated in fit with messages naming parameter, value and bound; bad data
and degenerate problems give a clear error or a regularised answer, never NaN."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr.anfis import ANFIS
from cdpr.anfis.datasets import three_input

X, Y, XC, YC = three_input()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"mfs_per_input": 1}, r"`mfs_per_input` must be >= 2, got 1"),
        ({"mfs_per_input": [2, 2]}, r"`mfs_per_input` must have one entry per input \(3\), got 2"),
        ({"mfs_per_input": [2, 2.5, 2]}, r"`mfs_per_input` must hold integers, got 2.5"),
        ({"mfs_per_input": 60}, r"`mfs_per_input` gives 216000 rules, must be <= 100000"),
        ({"mf_type": "tri"}, r"`mf_type` must be one of \['gauss', 'gbell', 'gauss2'\], got 'tri'"),
        ({"init": "random"}, r"`init` must be one of \['grid', 'fcm'\], got 'random'"),
        ({"method": "adam"}, r"`method` must be one of \['hybrid', 'lm', 'backprop'\]"),
        ({"epochs": 0}, r"`epochs` must be >= 1, got 0"),
        ({"epochs": 2.5}, r"`epochs` must be an integer, got 2.5"),
        ({"error_goal": -1.0}, r"`error_goal` must be >= 0.0, got -1.0"),
        ({"initial_step_size": 0.0}, r"`initial_step_size` must be > 0.0, got 0.0"),
        ({"initial_step_size": float("nan")}, r"`initial_step_size` must be finite"),
        ({"step_size_decrease_rate": 1.5}, r"`step_size_decrease_rate` must be <= 1.0, got 1.5"),
        ({"step_size_increase_rate": 0.5}, r"`step_size_increase_rate` must be >= 1.0, got 0.5"),
        ({"seed": "x"}, r"`seed` must be an integer or None, got 'x'"),
        ({"lse_regularization": -1e-3}, r"`lse_regularization` must be >= 0.0"),
    ],
)
def test_bad_hyper_parameters_are_named(params: dict, message: str) -> None:
    model = ANFIS(**params)  # __init__ only stores
    with pytest.raises(ValueError, match=message):
        model.fit(X, Y)


def test_bad_data_is_named() -> None:
    with pytest.raises(ValueError, match=r"`X` must have shape \(n, d\)"):
        ANFIS().fit(X[:, 0], Y)
    with pytest.raises(ValueError, match=r"`y` must have shape \(216,\) or \(216, k\)"):
        ANFIS().fit(X, Y[:-1])
    with pytest.raises(ValueError, match="must be finite"):
        ANFIS().fit(X, np.where(Y > 10, np.nan, Y))
    with pytest.raises(ValueError, match="`X_check` and `y_check` must be given together"):
        ANFIS().fit(X, Y, X_check=XC)
    with pytest.raises(ValueError, match="checking data must have 3 inputs and 1 outputs"):
        ANFIS().fit(X, Y, X_check=XC[:, :2], y_check=YC)


def test_constant_input_is_a_clear_error() -> None:
    flat = X.copy()
    flat[:, 1] = 2.0
    with pytest.raises(ValueError, match=r"input 1 of `X` is constant \(2.0\)"):
        ANFIS(mfs_per_input=2).fit(flat, Y)


def test_unfitted_model_refuses_to_predict() -> None:
    with pytest.raises(RuntimeError, match="not fitted"):
        ANFIS().predict(X)
    model = ANFIS(mfs_per_input=2, epochs=1).fit(X, Y)
    with pytest.raises(ValueError, match=r"`X` must have shape \(n, 3\)"):
        model.predict(X[:, :2])
    assert model.predict(X[0]).shape == (1,)


def test_rules_that_never_fire_get_a_regularised_answer() -> None:
    # Inputs in two clusters: most of the 4 x 4 x 4 grid's rules have no data near them, and
    # 10 points for 256 consequent parameters make the least squares singular.
    rng = np.random.default_rng(0)
    Xs = np.vstack([rng.normal(0, 0.01, (5, 3)), rng.normal(10, 0.01, (5, 3))])
    ys = Xs.sum(axis=1)
    model = ANFIS(mfs_per_input=4, mf_type="gauss", epochs=5).fit(Xs, ys)
    pred = model.predict(np.vstack([Xs, rng.uniform(-5, 15, (100, 3))]))
    assert np.all(np.isfinite(pred))
    assert np.all(np.isfinite(model.consequents_))
    np.testing.assert_allclose(model.predict(Xs), ys, rtol=0, atol=1e-3)


def test_duplicated_rows_and_huge_offsets_change_nothing() -> None:
    # Least squares run in standardised coordinates: moving the inputs 1e6 away and repeating
    # every row gives the same model.
    reference = ANFIS(mfs_per_input=2, epochs=5).fit(X, Y)
    shifted = ANFIS(mfs_per_input=2, epochs=5).fit(np.repeat(X, 3, axis=0) + 1e6, np.repeat(Y, 3))
    np.testing.assert_allclose(
        shifted.history_.train_rmse, reference.history_.train_rmse, rtol=1e-6, atol=0
    )
    np.testing.assert_allclose(shifted.predict(XC + 1e6), reference.predict(XC), rtol=1e-6, atol=0)
