"""A version's metrics on a stored dataset, read chunk by chunk: memory independent of the
dataset's size.

Each split's stored chunks (at most ``service.datasets.storage.CHUNK_ROWS`` rows) are read one
at a time, predicted in blocks (:func:`service.models.limits.predict`) and merged into the one
accumulator of :mod:`service.models.metrics`. The error histogram needs the range of every
error first, so its counts come from the errors kept in memory when they are small
(:data:`METRIC_ERRORS_KEPT_BYTES`, which holds about 2 million rows of 4 cables) and else from a
second pass over the chunks. The result is :func:`service.models.metrics.split_metrics` of the
whole arrays, to rounding (the sums are added in another order; the counts and the largest
errors are equal).

This runs inside the import request: predicting is the cost (rows x rules x cables), bounded by
the dataset limits and the rule limit, and a job would change what the import answers (the
version with its metrics, 201).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.anfis import ANFIS
from cdpr.types import FloatArray
from service.datasets import storage
from service.db.tables import Dataset
from service.models import limits
from service.models.metrics import HISTOGRAM_BINS, ErrorMoments, bin_counts

METRIC_ERRORS_KEPT_BYTES = 64 * 1024**2


class NotFinite(ValueError):
    """The model predicts a value that is not finite on a row of the dataset."""


def _chunks(
    session: Session, dataset: Dataset, split: str, model: ANFIS
) -> Iterator[tuple[int, FloatArray, FloatArray, FloatArray]]:
    """(first row, inputs, targets, predictions) of each stored chunk of the split."""
    start = 0
    for inputs, targets in storage.split_chunks(session, dataset, split):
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


def stored_split_metrics(
    session: Session, dataset: Dataset, split: str, model: ANFIS
) -> dict[str, Any]:
    """:func:`service.models.metrics.split_metrics` of ``model`` on one stored split, chunk by
    chunk (the split must have rows); NotFinite if a prediction is not finite."""
    moments = ErrorMoments()
    keep = (
        8 * int(dataset.n_cables) * int(dataset.n_train if split == "train" else dataset.n_check)
        <= METRIC_ERRORS_KEPT_BYTES
    )
    if not keep:
        moments.kept = None
    for _, _, targets, predicted in _chunks(session, dataset, split, model):
        moments.add(targets, predicted)
    edges = moments.edges()
    if moments.kept is not None:
        counts = moments.kept_counts(edges)
    else:
        counts = np.zeros((int(dataset.n_cables), HISTOGRAM_BINS), dtype=np.int64)
        for _, _, targets, predicted in _chunks(session, dataset, split, model):
            counts += bin_counts(predicted - targets, edges)
    return moments.result(counts, edges)


def metrics(session: Session, dataset: Dataset, model: ANFIS) -> dict[str, Any]:
    """Metrics of every non-empty split of a ready dataset, as a trained version has them."""
    out = {}
    for split, rows in (("train", dataset.n_train), ("check", dataset.n_check)):
        if int(rows or 0) > 0:
            out[split] = stored_split_metrics(session, dataset, split, model)
    return out
