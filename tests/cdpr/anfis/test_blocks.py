"""Constant-memory training and fast prediction: a fit in blocks of rows equals the one-block
fit; the traced peak of a fit does not grow with the rows; the fast predictor equals the general
kernel (``engine.evaluate``) on random models of every family, small and large batches, inside
and far outside the training range; BLAS is pinned to one thread during a fit."""

from __future__ import annotations

import tracemalloc
from typing import Any

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from cdpr.anfis import ANFIS, engine, training
from cdpr.anfis.membership import get_family
from cdpr.anfis.predictor import Predictor


def _data(n: int, outputs: int = 3, d: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (n, d))
    Y = np.sin(X @ rng.normal(size=(d, outputs))) + 0.1 * X[:, :1] ** 2
    return X, Y


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize(
    ("method", "mf_type", "mfs"),
    [
        ("hybrid", "gauss", 3),
        ("hybrid", "gbell", [2, 3, 2]),
        ("lm", "gauss", 2),
        ("lm", "gauss2", [3, 2, 2]),
        ("backprop", "gbell", 2),
    ],
)
def test_a_fit_in_blocks_equals_the_one_block_fit(method: str, mf_type: str, mfs: Any) -> None:
    """Summation order is all that differs. Levenberg–Marquardt amplifies rounding as its
    damping falls (on these data the one-block fit of rows in another order already differs
    by 1e-7 after 6 epochs, as it did before fits ran in blocks), so it is compared after 3."""
    X, Y = _data(600)
    Xc, Yc = _data(150, seed=1)

    def fit(block_rows: int) -> ANFIS:
        model = ANFIS(
            mfs_per_input=mfs,
            mf_type=mf_type,
            method=method,
            epochs=3 if method == "lm" else 6,
            initial_step_size=0.05,
        )
        return model.fit(X, Y, X_check=Xc, y_check=Yc, block_rows=block_rows)

    whole, blocked = fit(600), fit(77)  # 77: blocks of unequal length, the last one short
    for a, b in zip(blocked.premise_, whole.premise_, strict=True):
        assert _relative(a, b) < 1e-10
    assert _relative(blocked.consequents_, whole.consequents_) < 1e-10
    assert _relative(blocked.history_.train_rmse, whole.history_.train_rmse) < 1e-10
    assert blocked.history_.check_rmse is not None and whole.history_.check_rmse is not None
    assert _relative(blocked.history_.check_rmse, whole.history_.check_rmse) < 1e-10
    assert np.array_equal(blocked.history_.best_epoch, whole.history_.best_epoch)
    # and the fit learned something (not a model that stayed where it started)
    assert np.all(whole.history_.train_rmse[-1] < whole.history_.train_rmse[0])


def test_the_traced_peak_of_a_fit_does_not_grow_with_the_rows() -> None:
    """Same block size, 4x the rows: the peak grows by about the data's own arrays only."""
    peaks = []
    for n in (8_000, 32_000):
        X, Y = _data(n, outputs=4)
        tracemalloc.start()
        try:
            ANFIS(mfs_per_input=3, mf_type="gauss", epochs=2).fit(X, Y, block_rows=2_000)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        peaks.append(peak)
    data_growth = (32_000 - 8_000) * 8 * (3 + 4) * 3  # X, Y and their copies in the fit
    assert peaks[1] - peaks[0] < data_growth, peaks


def test_a_fit_pins_blas_to_one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    original = training._train

    def spy(*args: object, **kwargs: object) -> object:
        seen.extend(info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas")
        return original(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(training, "_train", spy)
    X, Y = _data(100)
    ANFIS(mfs_per_input=2, epochs=1).fit(X, Y)
    assert seen and set(seen) == {1}


def _random_system(name: str, n_mfs: list[int], k: int, seed: int):
    rng = np.random.default_rng(seed)
    family = get_family(name)
    X = rng.random((200, len(n_mfs)))
    premise = training.initial_premise(family, X, n_mfs, k, init="grid", seed=None)
    premise = [p * (1.0 + 0.1 * rng.standard_normal(p.shape)) for p in premise]
    training.clip_widths(family, premise, np.ones(len(n_mfs)))
    consequents = rng.standard_normal((k, int(np.prod(n_mfs)), len(n_mfs) + 1))
    return family, premise, engine.grid_rules(n_mfs), consequents


@pytest.mark.parametrize("name", ["gauss", "gbell", "gauss2"])
@pytest.mark.parametrize("n_mfs", [[2], [4], [3, 2], [3, 3], [2, 3, 4], [3, 3, 3]])
@pytest.mark.parametrize("k", [1, 4])
def test_the_fast_predictor_equals_the_general_kernel(name: str, n_mfs: list[int], k: int) -> None:
    family, premise, rules, consequents = _random_system(name, n_mfs, k, seed=len(n_mfs) + k)
    rng = np.random.default_rng(1)
    d = len(n_mfs)
    # inside the range, a little outside, and far outside (where exponents overflow)
    X = np.vstack([rng.uniform(-0.2, 1.2, (5000, d)), rng.uniform(-40.0, 40.0, (60, d))])
    fast = Predictor(family, premise, rules, consequents)
    # (X[:1], X[:16], X[4995:5005] and X[5000:5010] take the few-pose path of Gaussian systems)
    for rows in (X, X[:1], X[:16], X[:48], X[5000:5048], X[4990:5010], X[4995:5005], X[5000:5010]):
        expected = engine.evaluate(family, premise, rules, consequents, rows)
        got = fast(rows)
        assert got.shape == expected.shape
        scale = np.max(np.abs(expected), axis=1, keepdims=True)
        error = np.abs(got - expected) / scale
        assert np.all(error <= 1e-12), float(error.max())


def test_predict_uses_the_fast_path_and_follows_replaced_parameters() -> None:
    X, Y = _data(400, outputs=2)
    model = ANFIS(mfs_per_input=3, mf_type="gauss", epochs=3).fit(X, Y)
    before = model.predict(X[:5])
    model.consequents_ = model.consequents_ * 2.0
    after = model.predict(X[:5])
    np.testing.assert_allclose(after, 2.0 * before, rtol=1e-12)
    assert np.isfinite(model.predict(np.array([[1e200, 0.0, 0.0]]))).all()  # absurd, finite
    with pytest.raises(ValueError, match="finite"):
        model.predict(np.array([np.nan, 0.0, 0.0]))
