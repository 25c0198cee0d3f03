"""Sag surrogates in the core: what a model must offer, and the columns it predicts.

A surrogate replaces the catenary only: the chord is exact, so the cable length it implies is
the exact chord plus the predicted sag (docs/physics.md), and a pose the exact solve rejects
gets NaN, as in every other column. :func:`predict_sag` builds these columns for any
:class:`SagModel` (the core's ANFIS, the service's registered models) and an
:class:`~cdpr.statics.IKResult`; :func:`cdpr.trajectory.evaluate` and the service's IK route
both use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from cdpr.statics import IKResult
from cdpr.types import FloatArray


class SagModel(Protocol):
    """Anything that predicts the sag of every cable: ``predict(X (n, 3) m) -> (n, m)`` m
    (``(n,)`` for a one-cable model)."""

    def predict(self, X: ArrayLike) -> FloatArray: ...


@dataclass(frozen=True)
class PredictedSag:
    """A surrogate's sag at the poses of an IK result.

    Attributes
    ----------
    sag : (n, m) array, m
        Predicted sag; NaN where the exact status is not ``ok``.
    cable_length : (n, m) array, m
        The exact chord plus the predicted sag.
    """

    sag: FloatArray
    cable_length: FloatArray


def predict_sag(model: SagModel, result: IKResult) -> PredictedSag:
    """``model``'s sag at ``result``'s poses, masked by its status, and the length it implies.

    Raises
    ------
    ValueError
        If the model predicts another shape than ``result.sag_length``'s, naming ``surrogate``.
    """
    raw = np.asarray(model.predict(result.poses), dtype=np.float64)
    if raw.ndim == 1:
        raw = raw[:, None]
    if raw.shape != result.sag_length.shape:
        raise ValueError(f"`surrogate` predicts shape {raw.shape}, expected "
                         f"{result.sag_length.shape}")
    sag = np.where(result.ok[:, None], raw, np.nan)
    return PredictedSag(sag=sag, cable_length=result.chord_length + sag)
