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
    (``(n,)`` for a one-cable model); a platform surrogate reads the pose columns its
    ``input_columns_`` names (:func:`model_inputs`)."""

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


def model_inputs(model: SagModel, poses: ArrayLike) -> FloatArray:
    """The columns of poses (n, 3) or (n, 6) that ``model`` reads: its ``input_columns_``
    (a platform surrogate: the position and the angles its data varied), else x, y, z."""
    array = np.atleast_2d(np.asarray(poses, dtype=np.float64))
    columns = getattr(model, "input_columns_", None)
    return array[:, :3] if columns is None else array[:, list(columns)]


def out_of_domain(model: SagModel, X: ArrayLike) -> BoolArray:
    """(n,) True where a model input lies outside the box ``model`` was trained on: its
    ``in_domain(X)`` if it has one, else its ``input_range_`` (d, 2); all False for a model
    with neither. A non-finite input is out of the domain. ``X`` is (n, d), d the model's
    inputs (:func:`model_inputs`)."""
    points = np.atleast_2d(np.asarray(X, dtype=np.float64))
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
    inputs = model_inputs(model, result.poses)
    raw = np.asarray(model.predict(inputs), dtype=np.float64)
    if raw.ndim == 1:
        raw = raw[:, None]
    if raw.shape != result.sag_length.shape:
        raise ValueError(
            f"`surrogate` predicts shape {raw.shape}, expected {result.sag_length.shape}"
        )
    sag, clipped = clip_sag(np.where(result.ok[:, None], raw, np.nan), robot)
    outside = out_of_domain(model, inputs)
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


# A grid partition for six inputs: three membership functions per position coordinate and two
# per varied angle (27 x 8 = 216 rules for three angles, against 729 with three per input).
ANGLE_MFS = 2


def pose_partition(
    poses: FloatArray, params: dict[str, Any]
) -> tuple[tuple[int, ...], dict[str, Any]]:
    """The pose columns a surrogate of 6-number poses reads (x, y, z and every angle the data
    vary; a constant angle cannot be partitioned) and its hyper-parameters, with
    ``mfs_per_input`` defaulting to 3 per position and :data:`ANGLE_MFS` per angle (an int
    given applies to the position, the angles keep :data:`ANGLE_MFS`)."""
    varied = [3 + j for j in range(3) if np.ptp(poses[:, 3 + j]) > 0]
    columns = (0, 1, 2, *varied)
    mfs = params.get("mfs_per_input", 3)
    if isinstance(mfs, int | np.integer):
        params = {**params, "mfs_per_input": [int(mfs)] * 3 + [ANGLE_MFS] * len(varied)}
    return columns, params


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
    (``robot`` may be None for the ``sag`` target). Poses of a platform robot (n, 6) are fitted
    on x, y, z and the angles they vary (:func:`pose_partition`), target ``sag`` only.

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
    columns = None
    if points.ndim == 2 and points.shape[1] == 6:  # poses of a platform robot
        if target != "sag":
            raise ValueError(
                "`target` 'horizontal_force' projects onto a point mass's statics: "
                "use 'sag' for a platform robot's poses"
            )
        columns, params = pose_partition(points, params)
        points = points[:, list(columns)]
        if check_points is not None:
            check_points = check_points[:, list(columns)]
            X_check = check_points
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
        model.input_columns_ = columns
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
