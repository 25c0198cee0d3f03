"""Sag surrogates in the core: what a model must offer, and the columns it predicts.

A surrogate replaces the catenary only: the chord is exact, so the cable length it implies is
the exact chord plus the predicted sag (docs/physics.md), and a pose the exact solve rejects
gets NaN, as in every other column. :func:`predict_sag` builds these columns for any
:class:`SagModel` (the core's ANFIS, the service's registered models) and an
:class:`~cdpr.statics.IKResult`; :func:`cdpr.trajectory.evaluate` and the service's IK route
both use it.

An inextensible cable's sag (unstrained length minus chord) is never negative: a cable cannot
be shorter than the straight line between its ends. A fitted surrogate is a smooth function and
can dip below zero where the exact sag is near zero (short, taut cables: −0.31 mm at
[1, 1, 1] for a model of the paper's robot, docs/physics.md), so :func:`clip_sag` clips it
at zero for inextensible cables and says where it did. An elastic cable's sag can be
negative (the stretch of a taut cable exceeds its sag), and is left as predicted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.robot import Robot
from cdpr.statics import IKResult
from cdpr.types import FloatArray

BoolArray = NDArray[np.bool_]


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
    clipped : (n, m) bool array
        Where the model predicted a negative sag for an inextensible cable, now zero.
    """

    sag: FloatArray
    cable_length: FloatArray
    clipped: BoolArray


def clip_sag(sag: ArrayLike, robot: Robot | None) -> tuple[FloatArray, BoolArray]:
    """A predicted sag (..., m), m, clipped at zero for ``robot``'s inextensible cables (those
    without an axial stiffness), and where it was negative there; ``robot`` None clips
    nothing. NaN stays NaN."""
    values = np.asarray(sag, dtype=np.float64)
    if robot is None:
        return values, np.zeros(values.shape, dtype=bool)
    inextensible = robot.inverse_stiffness == 0.0
    if values.shape[-1:] != inextensible.shape:
        raise ValueError(f"`sag` has {values.shape[-1:]} cables, the robot {inextensible.size}")
    clipped = (values < 0.0) & inextensible
    return np.where(clipped, 0.0, values), clipped


def predict_sag(model: SagModel, result: IKResult, *, robot: Robot | None = None) -> PredictedSag:
    """``model``'s sag at ``result``'s poses, masked by its status, and the length it implies.

    With ``robot`` (the robot ``result`` was solved for), a negative sag of an inextensible
    cable is clipped at zero (:func:`clip_sag`); every caller that knows the robot passes it.

    Raises
    ------
    ValueError
        If the model predicts another shape than ``result.sag_length``'s, naming ``surrogate``.
    """
    raw = np.asarray(model.predict(result.poses), dtype=np.float64)
    if raw.ndim == 1:
        raw = raw[:, None]
    if raw.shape != result.sag_length.shape:
        raise ValueError(
            f"`surrogate` predicts shape {raw.shape}, expected {result.sag_length.shape}"
        )
    sag, clipped = clip_sag(np.where(result.ok[:, None], raw, np.nan), robot)
    return PredictedSag(sag=sag, cable_length=result.chord_length + sag, clipped=clipped)
