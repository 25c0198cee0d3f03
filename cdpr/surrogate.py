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

A model knows the box of its training inputs (``input_range_`` of :class:`~cdpr.anfis.ANFIS`,
or :meth:`in_domain` of any model that has one): a pose outside it is flagged
(``out_of_domain``), and with ``fallback`` its sag is the exact solve's rather than an
extrapolation.

:func:`fit_surrogate` trains the service's surrogate: the rule base learns ln H per cable and
predicts the sag through the catenary (:mod:`cdpr.anfis.targets`, target
``"horizontal_force"``), or the sag itself (``"sag"``, the seed's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.anfis import ANFIS
from cdpr.anfis.targets import TARGETS, HorizontalForce
from cdpr.anfis.training import Callback
from cdpr.geometry import check_choice
from cdpr.options import DEFAULT_STATICS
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
    out_of_domain : (n,) bool array
        Poses outside the box of the model's training inputs (False for a model that does
        not know its box); with ``fallback`` their sag and length are the exact solve's.
    """

    sag: FloatArray
    cable_length: FloatArray
    clipped: BoolArray
    out_of_domain: BoolArray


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


def out_of_domain(model: SagModel, X: ArrayLike) -> BoolArray:
    """(n,) True where a pose lies outside the box ``model`` was trained on: its
    ``in_domain(X)`` if it has one, else its ``input_range_`` (d, 2); all False for a model
    with neither. A non-finite pose is out of the domain."""
    points = np.asarray(X, dtype=np.float64).reshape(-1, 3)
    in_domain = getattr(model, "in_domain", None)
    if callable(in_domain):
        return ~np.asarray(in_domain(points), dtype=bool)
    bounds = getattr(model, "input_range_", None)
    if bounds is None:
        return np.zeros(points.shape[0], dtype=bool)
    box = np.asarray(bounds, dtype=np.float64)
    slack = 1e-9 * (box[:, 1] - box[:, 0])
    with np.errstate(invalid="ignore"):
        inside = np.all((points >= box[:, 0] - slack) & (points <= box[:, 1] + slack), axis=1)
    return ~inside


def predict_sag(
    model: SagModel, result: IKResult, *, robot: Robot | None = None, fallback: bool = False
) -> PredictedSag:
    """``model``'s sag at ``result``'s poses, masked by its status, and the length it implies.

    With ``robot`` (the robot ``result`` was solved for), a negative sag of an inextensible
    cable is clipped at zero (:func:`clip_sag`); every caller that knows the robot passes it.
    Poses outside the model's training box are flagged (``out_of_domain``); with
    ``fallback`` their sag is ``result``'s exact sag (and the length the exact chord plus it).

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
    outside = out_of_domain(model, result.poses)
    if fallback and np.any(outside):
        sag = np.where(outside[:, None], result.sag_length, sag)
        clipped = clipped & ~outside[:, None]
    return PredictedSag(
        sag=sag, cable_length=result.chord_length + sag, clipped=clipped, out_of_domain=outside
    )


def horizontal_force_target(robot: Robot, statics: str) -> HorizontalForce:
    """The target ``horizontal_force`` of ``robot``'s data made with ``statics``: its geometry,
    cable weights and stiffness, load and lower tension limit."""
    return HorizontalForce(
        anchors=robot.anchors,
        weight_per_length=robot.weight_per_length,
        inverse_stiffness=robot.inverse_stiffness,
        wrench=robot.wrench,
        statics=check_choice("statics", statics, ("decoupled", "coupled")),
        minimum_tension=float(robot.tension_limits[0]),
    )


def fit_surrogate(
    robot: Robot | None,
    X: ArrayLike,
    sag: ArrayLike,
    X_check: ArrayLike | None = None,
    sag_check: ArrayLike | None = None,
    *,
    target: str = "horizontal_force",
    statics: str = DEFAULT_STATICS,
    callback: Callback | None = None,
    **params: Any,
) -> ANFIS:
    """An ANFIS sag surrogate of ``robot`` fitted on poses X (n, 3) and their sag (n, m)
    (``robot`` may be None for the ``sag`` target).

    ``target="horizontal_force"`` fits ln H per cable (H inverted from the sag through the
    catenary of ``robot``'s cables) and attaches the
    :class:`~cdpr.anfis.targets.HorizontalForce` that turns it back into sag, projected onto
    the equilibrium of ``statics`` (the statics the data were made with); ``"sag"`` fits the
    sag itself (the seed's). ``params`` are :class:`~cdpr.anfis.ANFIS`'s hyper-parameters; the
    training history is in the units of the rule base's outputs (ln H, or m).
    """
    check_choice("target", target, TARGETS)
    check_choice("statics", statics, ("decoupled", "coupled"))
    points = np.asarray(X, dtype=np.float64)
    values = np.asarray(sag, dtype=np.float64)
    check_points = None if X_check is None else np.asarray(X_check, dtype=np.float64)
    has_check = check_points is not None and sag_check is not None and len(check_points) > 0
    model = ANFIS(**params)
    if target == "sag":
        model.fit(
            points,
            values,
            X_check=X_check if has_check else None,
            y_check=sag_check if has_check else None,
            callback=callback,
        )
        return model
    if robot is None:
        raise ValueError("`robot` is required for the target 'horizontal_force'")
    if values.ndim != 2 or values.shape[1] != robot.n_cables:
        raise ValueError(f"`sag` must be (n, {robot.n_cables}), got shape {values.shape}")
    physics = horizontal_force_target(robot, statics)
    # A sag at or below zero (a measurement's noise) means an unbounded H: kept at twice the
    # upper tension limit, which no valid pose reaches.
    ceiling = 2.0 * float(robot.tension_limits[1])
    outputs = np.log(np.minimum(physics.horizontal_force(points, values), ceiling))
    check_outputs = None
    if has_check:
        check_force = physics.horizontal_force(check_points, sag_check)  # type: ignore[arg-type]
        check_outputs = np.log(np.minimum(check_force, ceiling))
    model.fit(
        points,
        outputs,
        X_check=X_check if has_check else None,
        y_check=check_outputs,
        callback=callback,
    )
    model.target_ = physics
    return model
