"""A version's metrics on a stored dataset, read chunk by chunk: memory independent of the
dataset's size (issue 12: an import with a ``dataset_id`` no longer loads the whole dataset).

Each split's stored chunks (at most ``service.datasets.service.CHUNK_ROWS`` rows) are read one
at a time and predicted in blocks (:func:`service.models.limits.predict`). The sums of the
squared and absolute errors, the largest error and Pearson's co-moments are merged chunk by
chunk (Chan, Golub and LeVeque's pairwise update); the error histogram needs the range of every
error first, so its counts come from the errors kept in memory when they are small
(:data:`METRIC_ERRORS_KEPT_BYTES`, which holds about 2 million rows of 4 cables) and else from a
second pass over the chunks. The result is :func:`service.models.service.split_metrics` of the
whole arrays, to rounding (the sums are added in another order; the counts and the largest
errors are equal).

This runs inside the import request: predicting is the cost (rows x rules x cables), bounded by
the dataset limits and the rule limit, and a job would change what the import answers (the
version with its metrics, 201).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.anfis import ANFIS
from cdpr.types import FloatArray
from service.datasets import service as datasets
from service.db.tables import Dataset
from service.models import limits
from service.models.service import HISTOGRAM_BINS

METRIC_ERRORS_KEPT_BYTES = 64 * 1024**2


class NotFinite(ValueError):
    """The model predicts a value that is not finite on a row of the dataset."""


@dataclass
class _Moments:
    """Running sums of one split, per cable."""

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

    def result(self, counts: np.ndarray, edges: FloatArray) -> dict[str, Any]:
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


def _chunks(
    session: Session, dataset: Dataset, split: str, model: ANFIS
) -> Iterator[tuple[int, FloatArray, FloatArray, FloatArray]]:
    """(first row, inputs, targets, predictions) of each stored chunk of the split."""
    start = 0
    for inputs, targets in datasets.split_chunks(session, dataset, split):
        with np.errstate(all="ignore"):
            predicted = limits.predict(model, inputs)
        finite = np.isfinite(predicted).all(axis=1)
        if not finite.all():
            row = int(np.argmin(finite))
            point = ", ".join(f"{value:g}" for value in inputs[row])
            raise NotFinite(
                f"it predicts a value that is not finite on row {start + row + 1} "
                f"of the dataset's `{split}` split, at ({point}) m (a coefficient "
                "or membership parameter too large for float64)"
            )
        yield start, inputs, targets, predicted
        start += inputs.shape[0]


def _counts(errors: FloatArray, edges: FloatArray) -> np.ndarray:
    """(cables, bins) counts of the errors (n, cables) in the bins ``edges``."""
    return np.stack([np.histogram(column, bins=edges)[0] for column in errors.T]).astype(np.int64)


def split_metrics(session: Session, dataset: Dataset, split: str, model: ANFIS) -> dict[str, Any]:
    """:func:`service.models.service.split_metrics` of ``model`` on one split, chunk by chunk
    (the split must have rows); NotFinite if a prediction is not finite."""
    moments = _Moments()
    keep = (
        8 * int(dataset.n_cables) * int(dataset.n_train if split == "train" else dataset.n_check)
        <= METRIC_ERRORS_KEPT_BYTES
    )
    if not keep:
        moments.kept = None
    for _, _, targets, predicted in _chunks(session, dataset, split, model):
        moments.add(targets, predicted)
    # The edges of the 20 bins of every error: only the range matters to numpy's choice.
    edges = np.histogram_bin_edges(np.array([moments.low, moments.high]), bins=HISTOGRAM_BINS)
    if moments.kept is not None:
        counts = _counts(np.concatenate(moments.kept), edges)
    else:
        counts = np.zeros((int(dataset.n_cables), HISTOGRAM_BINS), dtype=np.int64)
        for _, _, targets, predicted in _chunks(session, dataset, split, model):
            counts += _counts(predicted - targets, edges)
    return moments.result(counts, edges)


def metrics(session: Session, dataset: Dataset, model: ANFIS) -> dict[str, Any]:
    """Metrics of every non-empty split of a ready dataset, as a trained version has them."""
    out = {}
    for split, rows in (("train", dataset.n_train), ("check", dataset.n_check)):
        if int(rows or 0) > 0:
            out[split] = split_metrics(session, dataset, split, model)
    return out
