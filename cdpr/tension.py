"""Tension distribution for the straight-line model (seed eq. 2-3), vectorised over poses.

``distribute(robot, poses, method=...)`` dispatches to ``lp`` (the paper's least sum, ties broken
by least norm), ``min_norm`` (least Euclidean norm) and ``closed_form`` (Pott's improved closed
form). The bounded problems share one engine, :func:`solve_bounded`, which statics reuses for the
sagging cable: for redundancy 1 (3 DOF, 4 cables) it solves the exact one-dimensional problem in
the null-space coordinate for all poses at once; for other cable counts it calls HiGHS per pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cdpr.geometry import CableGeometry, cable_geometry, check_choice
from cdpr.robot import Robot
from cdpr.solvers import (
    STATUS_INFEASIBLE,
    STATUS_INVALID,
    STATUS_OK,
    BoundedProblem,
    full_rank_rows,
    solve_bounded,
    solve_redundancy_one_rows,
)
from cdpr.types import FloatArray

TENSION_METHODS = ("lp", "min_norm", "closed_form")

__all__ = [
    "STATUS_INFEASIBLE",
    "STATUS_INVALID",
    "STATUS_OK",
    "TENSION_METHODS",
    "TensionResult",
    "closed_form",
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


def distribute(robot: Robot, poses: ArrayLike, method: str = "lp") -> TensionResult:
    """Cable tensions that hold the end effector in static equilibrium.

    Parameters
    ----------
    robot : Robot
    poses : (3,) or (n, 3) array, m
    method : {"lp", "min_norm", "closed_form"}

    Returns
    -------
    TensionResult
    """
    check_choice("method", method, TENSION_METHODS)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return distribute_on(robot, cable_geometry(robot, poses), method)


def distribute_on(robot: Robot, geometry: CableGeometry, method: str) -> TensionResult:
    """:func:`distribute` for a precomputed :class:`~cdpr.geometry.CableGeometry`."""
    n, m = geometry.chord_length.shape
    if m == 4 and method != "closed_form":
        return _distribute_four(robot, geometry, method)
    structure = geometry.structure_matrix
    rhs = np.broadcast_to(-robot.wrench, (n, 3))
    lower = np.full((n, m), robot.tension_limits[0])
    upper = np.full((n, m), robot.tension_limits[1])
    if method == "closed_form":
        tensions, status = closed_form(structure, rhs, lower, upper, geometry.valid)
    else:
        weights = np.ones((n, m))
        problem = BoundedProblem(
            matrix=structure,
            rhs=rhs,
            lower=lower,
            upper=upper,
            linear_cost=weights if method == "lp" else None,
            quad_offset=np.zeros((n, m)),
            quad_scale=weights,
        )
        tensions, status = solve_bounded(problem, geometry.valid)
    # NaN rows (not ok) stay NaN.
    force = np.einsum("nij,nj->ni", structure, tensions) + robot.wrench
    residual = np.sqrt(np.sum(force * force, axis=1))
    return TensionResult(tensions=tensions, status=status, residual=residual)


def _distribute_four(robot: Robot, geometry: CableGeometry, method: str) -> TensionResult:
    """Four cables: the rows-last redundancy-one solver fed straight from the geometry."""
    n = geometry.chord_length.shape[0]
    inv_chord = (1.0 / np.where(geometry.chord_length > 0, geometry.chord_length, np.inf)).T
    A = np.empty((3, 4, n))
    A[0] = geometry.dx.T * inv_chord
    A[1] = geometry.dy.T * inv_chord
    A[2] = geometry.dz.T * inv_chord
    r = np.broadcast_to(-robot.wrench[:, None], (3, n))
    low, high = robot.tension_limits
    ones = np.ones((4, 1))
    tensions, status = solve_redundancy_one_rows(
        A, r, low * ones, high * ones,
        linear_cost=ones if method == "lp" else None, quad_offset=0.0, quad_scale=1.0,
    )
    invalid = ~geometry.valid
    if np.any(invalid):
        tensions[invalid] = np.nan
        status[invalid] = STATUS_INVALID
    # U tau + W, with NaN rows (not ok) staying NaN.
    force = np.einsum("kjn,nj->kn", A, tensions) + robot.wrench[:, None]
    residual = np.sqrt(np.sum(force * force, axis=0))
    return TensionResult(tensions=tensions, status=status, residual=residual)


def closed_form(
    structure: FloatArray,
    rhs: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    valid: np.ndarray,
) -> tuple[FloatArray, np.ndarray]:
    """Pott's improved closed-form tension distribution, vectorised over poses.

    tau = tau_m - A^+ (A tau_m - b) with tau_m the middle of the limits; while a cable leaves
    its limits the one with the largest violation is fixed at that limit and the remaining
    cables are solved again, until all are within their limits (``ok``) or fewer cables than
    degrees of freedom remain (``infeasible``).

    Parameters
    ----------
    structure : (n, k, m) array
        A, the equilibrium matrix (k = 3 DOF).
    rhs : (n, k) array
        b, with A tau = b.
    lower, upper : (n, m) arrays
    valid : (n,) bool array
    """
    n, dof, m = structure.shape
    middle = 0.5 * (lower + upper)
    fixed = np.zeros((n, m), dtype=bool)
    fixed_value = np.zeros((n, m))
    tensions = np.full((n, m), np.nan)
    # A structure matrix of rank < dof cannot hold a general load: invalid, as for the others.
    valid = valid & full_rank_rows(structure)
    status = np.where(valid, STATUS_INFEASIBLE, STATUS_INVALID).astype("<U13")
    active = valid.copy()
    tolerance = 1e-9 * (1.0 + np.abs(upper))
    for _ in range(m - dof + 1):
        if not np.any(active):
            break
        idx = np.flatnonzero(active)
        free = ~fixed[idx]
        matrix = structure[idx] * free[:, None, :]
        base = np.where(free, middle[idx], fixed_value[idx])
        defect = rhs[idx] - np.einsum("nij,nj->ni", structure[idx], base)
        gram = np.einsum("nik,njk->nij", matrix, matrix)
        # Too few independent free cables: the reduced system cannot hold the load.
        conditioned = np.linalg.cond(gram) < 1e12
        safe_gram = np.where(conditioned[:, None, None], gram, np.eye(dof))
        multipliers = np.linalg.solve(safe_gram, defect[..., None])[..., 0]
        trial = base + np.einsum("nij,ni->nj", matrix, multipliers)
        violation_low = lower[idx] - trial
        violation_high = trial - upper[idx]
        violation = np.where(free, np.maximum(violation_low, violation_high), -np.inf)
        worst = np.argmax(violation, axis=1)
        worst_violation = violation[np.arange(idx.size), worst]
        within = conditioned & (worst_violation <= tolerance[idx, 0])
        done = idx[within]
        tensions[done] = np.clip(trial[within], lower[done], upper[done])
        status[done] = STATUS_OK
        active[done] = False
        # Fix the worst cable of the others at the limit it violates.
        again = conditioned & ~within
        rows = idx[again]
        cables = worst[again]
        fixed[rows, cables] = True
        fixed_value[rows, cables] = np.where(
            violation_low[again, cables] > violation_high[again, cables],
            lower[rows, cables],
            upper[rows, cables],
        )
        active[idx[~conditioned]] = False
        too_few = (m - fixed[rows].sum(axis=1)) < dof
        active[rows[too_few]] = False
    return tensions, status
