"""A version's metrics on a split, per cable: rmse, mae, max_abs_error, Pearson's r and an
error histogram.

One accumulator, :class:`ErrorMoments`, computes them whether the split is in memory (one
block: :func:`split_metrics`) or read chunk by chunk from the database
(:mod:`service.models.evaluation`). The sums of the squared and absolute errors, the largest
error and Pearson's co-moments are merged block by block (Chan, Golub and LeVeque's pairwise
update); with one block the result is what ``cdpr.anfis.metrics`` computes on the arrays. The
histogram's bins span every error of the split, so its counts are taken once that range is
known (:meth:`ErrorMoments.edges`, :func:`bin_counts`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cdpr.anfis import ANFIS
from cdpr.types import FloatArray
from service.models import limits

HISTOGRAM_BINS = 20
MEASURES = ("rmse", "mae", "max_abs_error", "r")


@dataclass
class ErrorMoments:
    """Running sums of one split, per cable; ``kept`` holds the errors of every block added
    (None: not kept, the histogram's counts then come from another pass)."""

    n: int = 0
    squared: FloatArray | None = None
    absolute: FloatArray | None = None
    largest: FloatArray | None = None
    low: float = np.inf
    high: float = -np.inf
    mean_t: FloatArray | None = None
    mean_p: FloatArray | None = None
    m2_t: FloatArray | None = None
    m2_p: FloatArray | None = None
    co: FloatArray | None = None
    kept: list[FloatArray] | None = field(default_factory=list)

    def add(self, targets: FloatArray, predicted: FloatArray) -> None:
        """Merge one block of rows: targets and predictions (rows, cables)."""
        errors = predicted - targets
        size = targets.shape[0]
        mean_t, mean_p = targets.mean(axis=0), predicted.mean(axis=0)
        dt, dp = targets - mean_t, predicted - mean_p
        block = ((dt * dt).sum(axis=0), (dp * dp).sum(axis=0), (dt * dp).sum(axis=0))
        if self.n == 0:
            self.squared = (errors * errors).sum(axis=0)
            self.absolute = np.abs(errors).sum(axis=0)
            self.largest = np.abs(errors).max(axis=0)
            self.mean_t, self.mean_p = mean_t, mean_p
            self.m2_t, self.m2_p, self.co = block
        else:
            assert self.squared is not None and self.absolute is not None
            assert self.largest is not None and self.mean_t is not None
            assert self.mean_p is not None and self.m2_t is not None
            assert self.m2_p is not None and self.co is not None
            self.squared = self.squared + (errors * errors).sum(axis=0)
            self.absolute = self.absolute + np.abs(errors).sum(axis=0)
            self.largest = np.maximum(self.largest, np.abs(errors).max(axis=0))
            total = self.n + size
            delta_t, delta_p = mean_t - self.mean_t, mean_p - self.mean_p
            weight = self.n * size / total
            self.m2_t = self.m2_t + block[0] + delta_t * delta_t * weight
            self.m2_p = self.m2_p + block[1] + delta_p * delta_p * weight
            self.co = self.co + block[2] + delta_t * delta_p * weight
            self.mean_t = self.mean_t + delta_t * size / total
            self.mean_p = self.mean_p + delta_p * size / total
        self.n += size
        self.low = min(self.low, float(errors.min()))
        self.high = max(self.high, float(errors.max()))
        if self.kept is not None:
            self.kept.append(errors)

    def edges(self) -> FloatArray:
        """The edges of the histogram's bins over every error added (numpy's choice for an
        integer number of bins depends only on the range)."""
        return np.histogram_bin_edges(np.array([self.low, self.high]), bins=HISTOGRAM_BINS)

    def kept_counts(self, edges: FloatArray) -> np.ndarray:
        """(cables, bins) counts of the kept errors."""
        assert self.kept is not None
        return bin_counts(np.concatenate(self.kept), edges)

    def result(self, counts: np.ndarray, edges: FloatArray) -> dict[str, Any]:
        """The split's metrics as a version stores them (r None where a side is constant)."""
        assert self.squared is not None and self.absolute is not None
        assert self.largest is not None and self.m2_t is not None and self.m2_p is not None
        assert self.co is not None
        denominator = np.sqrt(self.m2_t * self.m2_p)
        r = [None if d == 0.0 else float(c / d) for c, d in zip(self.co, denominator, strict=True)]
        return {
            "n": self.n,
            "rmse": np.sqrt(self.squared / self.n).tolist(),
            "mae": (self.absolute / self.n).tolist(),
            "max_abs_error": self.largest.tolist(),
            "r": r,
            "histogram": {"edges": edges.tolist(), "counts": counts.tolist()},
        }


def bin_counts(errors: FloatArray, edges: FloatArray) -> np.ndarray:
    """(cables, bins) counts of the errors (n, cables) in the bins ``edges``."""
    return np.stack([np.histogram(column, bins=edges)[0] for column in errors.T]).astype(np.int64)


def split_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, Any]:
    """The metrics of one split held in memory: targets and predictions (n, cables), n > 0."""
    moments = ErrorMoments()
    moments.add(y_true, y_pred)
    edges = moments.edges()
    return moments.result(moments.kept_counts(edges), edges)


def evaluate(model: ANFIS, splits: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """Metrics of every non-empty split {name: (inputs (n, 3), targets (n, m))}."""
    out = {}
    for split, (inputs, targets) in splits.items():
        if inputs.shape[0] > 0:
            predicted = limits.predict(model, inputs).reshape(targets.shape)
            out[split] = split_metrics(targets, predicted)
    return out
