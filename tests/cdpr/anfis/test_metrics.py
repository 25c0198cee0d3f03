"""Error measures on small cases worked by hand, column-wise for (n, k)."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr.anfis import metrics

TRUE = np.array([1.0, 2.0, 4.0, 8.0])
PRED = np.array([1.5, 2.0, 3.0, 8.0])  # errors +0.5, 0, -1, 0


def test_scalar_measures() -> None:
    assert metrics.rmse(TRUE, PRED) == pytest.approx(np.sqrt(1.25 / 4), rel=1e-15)
    assert metrics.mae(TRUE, PRED) == pytest.approx(1.5 / 4, rel=1e-15)
    assert metrics.max_abs_error(TRUE, PRED) == 1.0
    assert metrics.ape(TRUE, PRED) == pytest.approx(100 * (0.5 + 0.25) / 4, rel=1e-15)
    assert metrics.ndei(TRUE, PRED) == pytest.approx(np.sqrt(1.25 / 4) / np.std(TRUE), rel=1e-15)
    assert metrics.pearson_r(TRUE, PRED) == pytest.approx(np.corrcoef(TRUE, PRED)[0, 1], rel=1e-14)


def test_columns_are_independent() -> None:
    T = np.column_stack([TRUE, 2 * TRUE])
    P = np.column_stack([PRED, 2 * TRUE])
    np.testing.assert_allclose(metrics.rmse(T, P), [np.sqrt(1.25 / 4), 0.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(
        metrics.pearson_r(T, P), [np.corrcoef(TRUE, PRED)[0, 1], 1.0], rtol=1e-14, atol=0
    )
    counts, edges = metrics.error_histogram(T, P, bins=3)
    assert counts.shape == (3, 2) and edges.shape == (4,)
    np.testing.assert_array_equal(counts.sum(axis=0), [4, 4])


def test_histogram_of_one_column() -> None:
    counts, edges = metrics.error_histogram(TRUE, PRED, bins=[-1.5, -0.5, 0.25, 1.0])
    np.testing.assert_array_equal(counts, [1, 2, 1])
    np.testing.assert_array_equal(edges, [-1.5, -0.5, 0.25, 1.0])


def test_undefined_measures_are_errors() -> None:
    with pytest.raises(ValueError, match="same shape"):
        metrics.rmse(TRUE, PRED[:3])
    with pytest.raises(ValueError, match="`ape` is undefined for targets equal to 0"):
        metrics.ape(np.array([0.0, 1.0]), np.array([0.1, 1.0]))
    with pytest.raises(ValueError, match="constant"):
        metrics.pearson_r(np.ones(4), PRED)
    with pytest.raises(ValueError, match="constant"):
        metrics.ndei(np.ones(4), PRED)
    summary = metrics.summary(TRUE, PRED)
    assert set(summary) == {"rmse", "mae", "max_abs_error", "pearson_r"}
