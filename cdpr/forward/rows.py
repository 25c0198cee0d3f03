"""Reductions over the short cable axis of (k, m) arrays, column by column.

For a few cables numpy's reduction over a short last axis costs far more than m - 1 elementwise
operations on strided columns (docs/benchmarks.md has the measurement), so the forward solvers
reduce column by column; below :data:`FEW_ROWS` rows numpy's own reduction is one call and
quicker.
"""

from __future__ import annotations

import functools

import numpy as np

from cdpr.types import FloatArray

# Below this many rows numpy's own reductions are quicker (one call instead of m - 1).
FEW_ROWS = 64


def rows_sum(x: FloatArray) -> FloatArray:
    """Sum over the last axis of a (k, m) array, column by column (see the module)."""
    if x.shape[0] < FEW_ROWS:
        return x.sum(axis=1)
    total = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        total += x[:, j]
    return total


def rows_max(x: FloatArray) -> FloatArray:
    """Maximum over the last axis of a (k, m) array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return x.max(axis=1)
    return functools.reduce(np.maximum, (x[:, j] for j in range(x.shape[1])))


def rows_min(x: FloatArray) -> FloatArray:
    """Minimum over the last axis of a (k, m) array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return x.min(axis=1)
    return functools.reduce(np.minimum, (x[:, j] for j in range(x.shape[1])))


def rows_all(x: np.ndarray) -> np.ndarray:
    """All over the last axis of a (k, m) bool array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return np.asarray(x.all(axis=1))
    return functools.reduce(np.logical_and, (x[:, j] for j in range(x.shape[1])))


def rows_any(x: np.ndarray) -> np.ndarray:
    """Any over the last axis of a (k, m) bool array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return np.asarray(x.any(axis=1))
    return functools.reduce(np.logical_or, (x[:, j] for j in range(x.shape[1])))
