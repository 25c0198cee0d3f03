"""Tension distribution for the straight-line model (seed eq. 2-3), vectorised over poses.

``distribute(robot, poses, method=...)`` dispatches to ``lp`` (the paper's least sum, ties broken
by least norm), ``min_norm`` (least Euclidean norm) and ``closed_form`` (Pott's improved closed
form). This module builds the problems; :mod:`cdpr.bounded` solves them (the engine statics
reuses for the sagging cable): for redundancy 1 (3 DOF, 4 cables) the exact one-dimensional
problem in the null-space coordinate for all poses at once, for other cable counts HiGHS per pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cdpr.bounded import BoundedProblem, closed_form, solve_bounded, solve_redundancy_one_rows
from cdpr.geometry import CableGeometry
from cdpr.options import DEFAULT, TENSION_METHODS, TensionMethod, tension_method
from cdpr.platform.geometry import robot_geometry
from cdpr.robot import Robot
from cdpr.status import STATUS_INFEASIBLE, STATUS_INVALID, STATUS_OK
from cdpr.types import FloatArray

__all__ = [
    "STATUS_INFEASIBLE",
    "STATUS_INVALID",
    "STATUS_OK",
    "TENSION_METHODS",
    "TensionResult",
    "distribute",
    "distribute_on",
]


@dataclass(frozen=True)
class TensionResult:
    """Cable tensions of the straight-line model.

    Attributes
    ----------
    tensions : (n, m) array, N
        NaN in rows whose status is not ``ok``.
    status : (n,) str array
        ``ok``, ``infeasible`` (no tensions within the limits: P is outside the wrench-feasible
        workspace) or ``invalid`` (P not finite, on an anchor, or a singular structure matrix).
    residual : (n,) array, N
        |U tau + W|, the equilibrium error of the returned tensions (NaN where not ok).
    """

    tensions: FloatArray
    status: np.ndarray
    residual: FloatArray

    @property
    def ok(self) -> np.ndarray:
        return np.asarray(self.status == STATUS_OK)


def distribute(robot: Robot, poses: ArrayLike, method: str | None = None) -> TensionResult:
    """Cable tensions that hold the end effector in static equilibrium.

    Parameters
    ----------
    robot : Robot
    poses : (3,) or (n, 3) array, m; (6,) or (n, 6), m and rad, for a platform robot
    method : {"lp", "min_norm", "closed_form"}, optional
        Default: :class:`~cdpr.options.IKOptions`' ``tension_method`` (``lp``).

    Returns
    -------
    TensionResult
    """
    entry = tension_method(DEFAULT.tension_method if method is None else method, "method")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return distribute_on(robot, robot_geometry(robot, poses), entry)


def distribute_on(robot: Robot, geometry: CableGeometry, method: TensionMethod) -> TensionResult:
    """:func:`distribute` for a precomputed :class:`~cdpr.geometry.CableGeometry`."""
    n, m = geometry.chord_length.shape
    if m == 4 and geometry.lever_arms is None and not method.pott_closed_form:
        return _distribute_four(robot, geometry, method)
    # (n, 3, m) and W for a point mass; (n, 6, m) and the wrench for a platform.
    structure = geometry.structure_matrix
    load = geometry.load(robot)
    rhs = -load
    low, high = (float(x) for x in robot.tension_limits)
    lower = np.full((n, m), low)
    upper = np.full((n, m), high)
    if method.pott_closed_form:
        tensions, status = closed_form(structure, rhs, lower, upper, geometry.valid)
    else:
        linear_cost, quad_offset, quad_scale = method.costs(
            np.zeros((n, m)), np.ones((n, m)), 0.5 * (low + high)
        )
        problem = BoundedProblem(
            matrix=structure,
            rhs=rhs,
            lower=lower,
            upper=upper,
            linear_cost=linear_cost,
            quad_offset=quad_offset,
            quad_scale=quad_scale,
        )
        tensions, status = solve_bounded(problem, geometry.valid)
    # The force rows' residual (NaN rows, not ok, stay NaN).
    force = np.einsum("nij,nj->ni", structure[:, :3], tensions) + load[:, :3]
    residual = np.sqrt(np.sum(force * force, axis=1))
    return TensionResult(tensions=tensions, status=status, residual=residual)


def _distribute_four(robot: Robot, geometry: CableGeometry, method: TensionMethod) -> TensionResult:
    """Four cables: the rows-last redundancy-one solver fed straight from the geometry."""
    n = geometry.chord_length.shape[0]
    inv_chord = (1.0 / np.where(geometry.chord_length > 0, geometry.chord_length, np.inf)).T
    A = np.empty((3, 4, n))
    A[0] = geometry.dx.T * inv_chord
    A[1] = geometry.dy.T * inv_chord
    A[2] = geometry.dz.T * inv_chord
    r = np.broadcast_to(-robot.wrench[:, None], (3, n))
    low, high = (float(x) for x in robot.tension_limits)
    ones = np.ones((4, 1))  # per-cable arrays shared by all poses (rows-last layout)
    linear_cost, quad_offset, quad_scale = method.costs(np.zeros((4, 1)), ones, 0.5 * (low + high))
    tensions, status = solve_redundancy_one_rows(
        A,
        r,
        low * ones,
        high * ones,
        linear_cost=linear_cost,
        quad_offset=quad_offset,
        quad_scale=quad_scale,
    )
    invalid = ~geometry.valid
    if np.any(invalid):
        tensions[invalid] = np.nan
        status[invalid] = STATUS_INVALID
    # U tau + W, with NaN rows (not ok) staying NaN.
    force = np.einsum("kjn,nj->kn", A, tensions) + robot.wrench[:, None]
    residual = np.sqrt(np.sum(force * force, axis=0))
    return TensionResult(tensions=tensions, status=status, residual=residual)
