"""What a cable model costs at the end effector: its positioning error.

A cable model decides the lengths the winches pay out for a commanded pose P: the chords
(``straight``), the seed paper's decoupled statics (``decoupled``), a sag surrogate's chord plus
predicted sag (``surrogate``) or the exact coupled statics (``coupled``). The robot then settles
where the exact physics puts it for those lengths, :func:`cdpr.forward.forward_kinematics` with
sagging cables (the coupled equilibrium); the positioning error is the distance from there to P.
It is zero for ``coupled`` by construction. :func:`positioning_error` computes it per pose for
several models, :func:`workspace_map` over a grid of the workspace box.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cdpr.forward import forward_kinematics
from cdpr.geometry import check_choice
from cdpr.options import DEFAULT_STATICS, DEFAULT_TENSION_METHOD
from cdpr.platform.geometry import robot_geometry
from cdpr.platform.orientations import resolve_orientation, with_orientation
from cdpr.platform.pose import orientation_error, robot_poses, rotation_matrices
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.status import STATUS_DTYPE, STATUS_INVALID, STATUS_OK
from cdpr.surrogate import SagModel, predict_sag
from cdpr.types import FloatArray
from cdpr.workspace import grid_points, resolve_box

POSITION_MODELS = ("straight", "decoupled", "surrogate", "coupled")
# Rows a caller leaves out (``where``) get this status and NaN.
STATUS_SKIPPED = "skipped"


def check_models(
    models: Sequence[str], surrogate: SagModel | None, *, name: str = "position_error"
) -> tuple[str, ...]:
    """The models as a tuple, each checked; a surrogate is required for ``surrogate``."""
    if isinstance(models, str):
        models = (models,)
    chosen = tuple(check_choice(name, model, POSITION_MODELS) for model in models)
    if len(set(chosen)) != len(chosen):
        raise ValueError(f"`{name}` names a model twice: {list(chosen)}")
    if "surrogate" in chosen and surrogate is None:
        raise ValueError(f"`{name}` includes 'surrogate': give the `surrogate` that predicts sag")
    return chosen


def model_cable_lengths(
    robot: Robot,
    poses: ArrayLike,
    model: str,
    *,
    tension_method: str = DEFAULT_TENSION_METHOD,
    surrogate: SagModel | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """The unstrained lengths (n, m) a model pays out for the poses, and its status (n,)."""
    points = robot_poses(robot, poses)
    check_choice("model", model, POSITION_MODELS)
    if model in ("decoupled", "coupled"):
        ik = inverse_kinematics(
            robot, points, cable_model="catenary", tension_method=tension_method, statics=model
        )
        return ik.cable_length, ik.status
    if model == "straight":
        geometry = robot_geometry(robot, points)
        status = np.where(geometry.valid, STATUS_OK, STATUS_INVALID).astype(STATUS_DTYPE)
        return np.where(geometry.valid[:, None], geometry.chord_length, np.nan), status
    if surrogate is None:
        raise ValueError("`surrogate` is required for the model 'surrogate'")
    # The exact chord plus the predicted sag, where the seed's statics solves the pose.
    ik = inverse_kinematics(
        robot, points, cable_model="catenary", tension_method=tension_method, statics="decoupled"
    )
    lengths = predict_sag(surrogate, ik, robot=robot).cable_length
    status = ik.status.copy()
    status[(status == STATUS_OK) & ~np.all(np.isfinite(lengths), axis=1)] = STATUS_INVALID
    return lengths, status


@dataclass(frozen=True)
class PositioningError:
    """Where the end effector settles, per model, when sent to n poses.

    Attributes
    ----------
    poses : (n, 3) array, m
        The commanded poses.
    models : tuple of str
    cable_length : dict of (n, m) arrays, m
        What each model paid out.
    reached : dict of (n, 3) arrays, m ((n, 6), m and rad, for a platform robot)
        Where the effector settles for those lengths (exact, sagging cables).
    offset : dict of (n, 3) arrays, m
        reached - commanded, of the position.
    error : dict of (n,) arrays, m
        |offset|. NaN where the model gave no lengths or the lengths no equilibrium.
    status : dict of (n,) str arrays
        The model's own status where it gave no lengths (e.g. ``infeasible``), else the forward
        kinematics' (``ok``, ``unreachable``, ...); ``skipped`` for rows left out.
    orientation_error : dict of (n,) arrays, rad
        Platform robots only (empty for a point mass): the angle of R_commanded^T R_reached,
        reported apart from the position's error.
    """

    poses: FloatArray
    models: tuple[str, ...]
    cable_length: dict[str, FloatArray]
    reached: dict[str, FloatArray]
    offset: dict[str, FloatArray]
    error: dict[str, FloatArray]
    status: dict[str, np.ndarray]
    orientation_error: dict[str, FloatArray] = field(default_factory=dict)

    def summary(self, where: ArrayLike | None = None) -> dict[str, dict[str, Any]]:
        """Per model: ``max`` and ``rmse`` (m) and the ``max_node`` over the rows ``where``
        (all by default) with an error, and how many rows that is (``nodes``)."""
        mask = np.ones(self.poses.shape[0], dtype=bool) if where is None else np.asarray(where)
        out: dict[str, dict[str, Any]] = {}
        for model in self.models:
            error = np.where(mask, self.error[model], np.nan)
            finite = np.isfinite(error)
            if not np.any(finite):
                out[model] = {"max": None, "rmse": None, "max_node": None, "nodes": 0}
                continue
            node = int(np.nanargmax(error))
            out[model] = {
                "max": float(error[node]),
                "rmse": float(np.sqrt(np.mean(error[finite] ** 2))),
                "max_node": node,
                "nodes": int(finite.sum()),
            }
            if model in self.orientation_error:  # a platform: the orientation's, in rad
                angle = self.orientation_error[model][finite & mask]
                out[model]["orientation_max"] = float(angle.max())
                out[model]["orientation_rmse"] = float(np.sqrt(np.mean(angle**2)))
        return out

    def to_columns(self) -> dict[str, Any]:
        """Per model, column-oriented and JSON-ready (None for NaN)."""

        def listed(value: np.ndarray) -> list[Any]:
            if value.dtype.kind in "US":
                return value.tolist()
            cleaned = value.astype(object)
            cleaned[~np.isfinite(value)] = None
            return cleaned.tolist()

        return {
            model: {
                "status": listed(self.status[model]),
                "position_error": listed(self.error[model]),
                "offset": listed(self.offset[model]),
                "reached": listed(self.reached[model]),
                "cable_length": listed(self.cable_length[model]),
            }
            | (
                {"orientation_error": listed(self.orientation_error[model])}
                if model in self.orientation_error
                else {}
            )
            for model in self.models
        }


def positioning_error(
    robot: Robot,
    poses: ArrayLike,
    models: Sequence[str] = ("straight", "decoupled", "surrogate"),
    *,
    tension_method: str = DEFAULT_TENSION_METHOD,
    surrogate: SagModel | None = None,
    where: ArrayLike | None = None,
) -> PositioningError:
    """The positioning error of each model at each pose.

    Parameters
    ----------
    robot : Robot
    poses : (3,) or (n, 3) array, m; (6,) or (n, 6), m and rad, for a platform robot
        Commanded poses.
    models : sequence of {"straight", "decoupled", "surrogate", "coupled"}
    tension_method : {"lp", "min_norm", "closed_form"}
        For the models that distribute tensions (``decoupled``, ``coupled``).
    surrogate : SagModel, optional
        Required for ``surrogate``: ``predict(poses (n, 3)) -> sag (n, m)``.
    where : (n,) bool array, optional
        Only these rows are solved; the others are NaN with status ``skipped``.

    Returns
    -------
    PositioningError
        Each forward kinematics starts at the commanded pose (the effector lands near it).
    """
    chosen = check_models(models, surrogate, name="models")
    points = robot_poses(robot, poses)
    n = points.shape[0]
    selected = np.ones(n, dtype=bool) if where is None else np.asarray(where, dtype=bool)
    if selected.shape != (n,):
        raise ValueError(f"`where` must be one bool per pose ({n}), got shape {selected.shape}")
    m = robot.n_cables
    fields: dict[str, dict[str, Any]] = {
        key: {} for key in ("cable_length", "reached", "offset", "error", "status")
    }
    turned: dict[str, FloatArray] = {}
    rows = np.flatnonzero(selected)
    for model in chosen:
        lengths = np.full((n, m), np.nan)
        reached = np.full((n, points.shape[1]), np.nan)
        status = np.full(n, STATUS_SKIPPED, dtype=STATUS_DTYPE)
        if rows.size:
            paid, paid_status = model_cable_lengths(
                robot, points[rows], model, tension_method=tension_method, surrogate=surrogate
            )
            lengths[rows] = paid
            status[rows] = paid_status
            solve = rows[paid_status == STATUS_OK]
            if solve.size:
                fk = forward_kinematics(robot, lengths[solve], initial_poses=points[solve])
                reached[solve] = fk.poses
                status[solve] = fk.status
        offset = reached[:, :3] - points[:, :3]
        if robot.platform is not None:
            angle = np.full(n, np.nan)
            both = np.all(np.isfinite(reached), axis=1)
            angle[both] = orientation_error(
                rotation_matrices(points[both, 3:]), rotation_matrices(reached[both, 3:])
            )
            turned[model] = angle
        fields["cable_length"][model] = lengths
        fields["reached"][model] = reached
        fields["offset"][model] = offset
        fields["error"][model] = np.sqrt(np.sum(offset * offset, axis=1))
        fields["status"][model] = status
    return PositioningError(poses=points, models=chosen, orientation_error=turned, **fields)


@dataclass(frozen=True)
class PositioningMap:
    """The positioning error of each model over a regular grid of the workspace box.

    Attributes
    ----------
    box : ((3,), (3,)) arrays, m
    shape : (nx, ny, nz)
    points : (nx ny nz, 3) array, m
        The grid, as :func:`cdpr.workspace.grid_points` orders it (x slowest, z fastest).
    feasible : (nx ny nz,) bool array
        Inside the workspace (the exact inverse kinematics solves the point); the error is
        computed there only.
    result : PositioningError
    """

    box: tuple[FloatArray, FloatArray]
    shape: tuple[int, int, int]
    points: FloatArray
    feasible: np.ndarray
    result: PositioningError

    @property
    def models(self) -> tuple[str, ...]:
        return self.result.models

    def grid(self, model: str) -> FloatArray:
        """The error of ``model`` as an (nx, ny, nz) array, m (NaN outside the workspace)."""
        check_choice("model", model, self.models)
        return self.result.error[model].reshape(self.shape)

    def summary(self) -> dict[str, dict[str, Any]]:
        """Max and RMSE per model over the feasible grid points."""
        return self.result.summary(self.feasible)

    def to_columns(self) -> dict[str, Any]:
        """JSON-ready: the box, the shape, the points, which are feasible, and per model the
        error at every point (None outside the workspace) and its summary."""

        def listed(value: FloatArray) -> list[Any]:
            cleaned = value.astype(object)
            cleaned[~np.isfinite(value)] = None
            return cleaned.tolist()

        return {
            "box": {"min": self.box[0].tolist(), "max": self.box[1].tolist()},
            "shape": list(self.shape),
            "points": self.points.tolist(),
            "feasible": self.feasible.tolist(),
            "position_error": {model: listed(self.result.error[model]) for model in self.models},
            "summary": self.summary(),
        }


def workspace_map(
    robot: Robot,
    models: Sequence[str] = ("straight", "decoupled", "surrogate"),
    *,
    box: ArrayLike | None = None,
    shape: tuple[int, int, int] = (25, 25, 12),
    tension_method: str = DEFAULT_TENSION_METHOD,
    statics: str = DEFAULT_STATICS,
    surrogate: SagModel | None = None,
    orientation: ArrayLike | None = None,
) -> PositioningMap:
    """The positioning error of each model at the feasible nodes of a grid over the box.

    Parameters
    ----------
    box : ((3,), (3,)), optional
        Defaults to the robot's ``workspace_box``.
    shape : (nx, ny, nz)
        Nodes per axis, corners included (an axis of one node is at the middle of the box).
    statics : {"decoupled", "coupled"}
        Which inverse kinematics decides the workspace (as in ``trajectory.evaluate``).
    orientation : (3,) array, rad, optional
        A platform robot's (roll, pitch, yaw) at every node (default zero): a
        constant-orientation map; ``points`` are then 6-number poses.
    """
    chosen = check_models(models, surrogate, name="models")
    low, high = resolve_box(robot, box)
    counts = tuple(int(s) for s in shape)
    points = with_orientation(
        grid_points((low, high), counts),  # type: ignore[arg-type]
        resolve_orientation(robot, orientation),
    )
    feasible = inverse_kinematics(
        robot, points, cable_model="catenary", tension_method=tension_method, statics=statics
    ).ok
    result = positioning_error(
        robot, points, chosen, tension_method=tension_method, surrogate=surrogate, where=feasible
    )
    return PositioningMap(
        box=(low, high),
        shape=counts,  # type: ignore[arg-type]
        points=points,
        feasible=feasible,
        result=result,
    )
