"""Error measures of surrogate models, column-wise for (n, k) arrays.

Every function takes targets and predictions of shape (n,) or (n, k) and returns a float or a
(k,) array. ``ape`` and ``ndei`` are the measures of Jang (1993): average percentage error and
the non-dimensional error index (RMSE divided by the standard deviation of the target).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.types import FloatArray


def _pair(y_true: ArrayLike, y_pred: ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(y_true, dtype=float)
    p = np.asarray(y_pred, dtype=float)
    if t.shape != p.shape or t.ndim not in (1, 2) or t.shape[0] == 0:
        raise ValueError(
            f"`y_true` and `y_pred` must have the same shape (n,) or (n, k), got {t.shape} "
            f"and {p.shape}"
        )
    return t, p


def _out(value: FloatArray) -> float | FloatArray:
    return float(value) if np.ndim(value) == 0 else np.asarray(value)


def rmse(y_true: ArrayLike, y_pred: ArrayLike) -> float | FloatArray:
    """Root-mean-square error."""
    t, p = _pair(y_true, y_pred)
    return _out(np.sqrt(np.mean((p - t) ** 2, axis=0)))


def mae(y_true: ArrayLike, y_pred: ArrayLike) -> float | FloatArray:
    """Mean absolute error."""
    t, p = _pair(y_true, y_pred)
    return _out(np.mean(np.abs(p - t), axis=0))


def max_abs_error(y_true: ArrayLike, y_pred: ArrayLike) -> float | FloatArray:
    """Largest absolute error."""
    t, p = _pair(y_true, y_pred)
    return _out(np.max(np.abs(p - t), axis=0))


def pearson_r(y_true: ArrayLike, y_pred: ArrayLike) -> float | FloatArray:
    """Pearson correlation coefficient; ValueError if either side is constant."""
    t, p = _pair(y_true, y_pred)
    dt = t - t.mean(axis=0)
    dp = p - p.mean(axis=0)
    denominator = np.sqrt((dt**2).sum(axis=0) * (dp**2).sum(axis=0))
    if np.any(denominator == 0.0):
        raise ValueError("`pearson_r` is undefined when `y_true` or `y_pred` is constant")
    return _out((dt * dp).sum(axis=0) / denominator)


def ape(y_true: ArrayLike, y_pred: ArrayLike) -> float | FloatArray:
    """Average percentage error, 100 / n * sum |y_pred - y_true| / |y_true| (Jang's APE).

    ValueError if a target is 0 (the measure is undefined there).
    """
    t, p = _pair(y_true, y_pred)
    if np.any(t == 0.0):
        raise ValueError("`ape` is undefined for targets equal to 0")
    return _out(100.0 * np.mean(np.abs(p - t) / np.abs(t), axis=0))


def ndei(y_true: ArrayLike, y_pred: ArrayLike) -> float | FloatArray:
    """Non-dimensional error index: RMSE / standard deviation of the targets."""
    t, p = _pair(y_true, y_pred)
    spread = t.std(axis=0)
    if np.any(spread == 0.0):
        raise ValueError("`ndei` is undefined for constant targets")
    return _out(np.sqrt(np.mean((p - t) ** 2, axis=0)) / spread)


def error_histogram(
    y_true: ArrayLike, y_pred: ArrayLike, bins: int | ArrayLike = 20
) -> tuple[NDArray[np.int64], FloatArray]:
    """Histogram of the errors ``y_pred - y_true``.

    Returns
    -------
    counts : (n_bins,) or (n_bins, k) int array.
    edges : (n_bins + 1,) array, shared by every column.
    """
    t, p = _pair(y_true, y_pred)
    errors = p - t
    edges = np.histogram_bin_edges(errors, bins=bins)
    if errors.ndim == 1:
        return np.histogram(errors, bins=edges)[0].astype(np.int64), edges
    counts = np.stack([np.histogram(col, bins=edges)[0] for col in errors.T], axis=1)
    return counts.astype(np.int64), edges


def summary(y_true: ArrayLike, y_pred: ArrayLike) -> dict[str, float | FloatArray]:
    """rmse, mae, max_abs_error and pearson_r together."""
    return {
        "rmse": rmse(y_true, y_pred),
        "mae": mae(y_true, y_pred),
        "max_abs_error": max_abs_error(y_true, y_pred),
        "pearson_r": pearson_r(y_true, y_pred),
    }
