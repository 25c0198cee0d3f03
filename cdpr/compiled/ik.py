"""Inverse kinematics, pose by pose in one compiled call: the straight model and the decoupled
statics of :mod:`cdpr.statics`, with the four-cable tension distribution of
:mod:`cdpr.bounded.segment` (``lp`` with its least-norm tie-break, and ``min_norm``).

:func:`inverse_kinematics` returns the :class:`~cdpr.statics.IKResult` of the numpy reference
(to rounding), or None where the compiled path does not apply (the coupled statics): the caller
then runs the reference. Other cable counts and Pott's ``closed_form`` take their tensions from
the reference's tension distribution (HiGHS per pose for more than four cables: an LP solver
numba cannot replace), then the compiled catenaries.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from cdpr.bounded.problem import FEASIBILITY_RTOL, SINGULAR_RTOL, STATUS_DTYPE, TIE_RTOL
from cdpr.compiled._jit import jit
from cdpr.compiled.catenary import (
    INF,
    NAN,
    clip,
    fmax,
    fmin,
    isfinite,
    max_deflection,
    solve_given_horizontal,
    vertical_cable_length,
)
from cdpr.geometry import ANCHOR_CLEARANCE
from cdpr.types import FloatArray

if TYPE_CHECKING:
    from cdpr.options import IKOptions
    from cdpr.robot import Robot
    from cdpr.statics import IKResult

# Status codes of the kernels, indices into STATUS_NAMES (the order of cdpr.statics.STATUSES).
OK, INFEASIBLE, INVALID, NOT_CONVERGED = 0, 1, 2, 3
STATUS_NAMES = np.array(["ok", "infeasible", "invalid", "not_converged"], dtype=STATUS_DTYPE)

# Modes of the cable stage.
DECOUPLED, STRAIGHT, STRETCHED = 0, 1, 2
# Output planes of the (10, n, m) result array, in IKResult's order of its (n, m) fields.
PLANES = (
    "chord_length",
    "cable_length",
    "sag_length",
    "max_deflection",
    "horizontal_tension",
    "vertical_force",
    "tension_anchor",
    "tension_effector",
)
VERTICAL_SPAN = 1e-9  # cdpr.statics.VERTICAL_SPAN (statics imports this module's caller)


@jit
def _det3(
    a0: float, a1: float, a2: float, b0: float, b1: float, b2: float, c0: float, c1: float, c2: float
) -> float:
    """``segment._det3`` of the columns a, b, c."""
    return a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)


@jit
def tension_four(
    A: FloatArray, r0: float, r1: float, r2: float, low: float, high: float, lp: bool, x: FloatArray
) -> int:
    """``segment.solve_redundancy_one_rows`` for one pose of the straight model: A (3, 4), the
    load r, limits [low, high] for every cable, the least sum (``lp``, ties by least norm) or
    the least norm. Writes x (4,) (NaN unless ok); returns the status code."""
    null = np.empty(4)
    null[0] = _det3(A[0, 1], A[1, 1], A[2, 1], A[0, 2], A[1, 2], A[2, 2], A[0, 3], A[1, 3], A[2, 3])
    null[1] = -_det3(A[0, 0], A[1, 0], A[2, 0], A[0, 2], A[1, 2], A[2, 2], A[0, 3], A[1, 3], A[2, 3])
    null[2] = _det3(A[0, 0], A[1, 0], A[2, 0], A[0, 1], A[1, 1], A[2, 1], A[0, 3], A[1, 3], A[2, 3])
    null[3] = -_det3(A[0, 0], A[1, 0], A[2, 0], A[0, 1], A[1, 1], A[2, 1], A[0, 2], A[1, 2], A[2, 2])
    largest = NAN
    for j in range(4):
        column = A[0, j] * A[0, j] + A[1, j] * A[1, j] + A[2, j] * A[2, j]
        largest = column if j == 0 else fmax(largest, column)
    scale = largest**1.5
    length = math.sqrt(null[0] * null[0] + null[1] * null[1] + null[2] * null[2] + null[3] * null[3])
    full_rank = length > SINGULAR_RTOL * fmax(scale, 2.2250738585072014e-308)
    divisor = length if full_rank else 1.0
    for j in range(4):
        null[j] /= divisor
    # particular solution: A^T (A A^T)^-1 r by the adjugate
    g00 = A[0, 0] * A[0, 0] + A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[0, 3] * A[0, 3]
    g01 = A[0, 0] * A[1, 0] + A[0, 1] * A[1, 1] + A[0, 2] * A[1, 2] + A[0, 3] * A[1, 3]
    g02 = A[0, 0] * A[2, 0] + A[0, 1] * A[2, 1] + A[0, 2] * A[2, 2] + A[0, 3] * A[2, 3]
    g11 = A[1, 0] * A[1, 0] + A[1, 1] * A[1, 1] + A[1, 2] * A[1, 2] + A[1, 3] * A[1, 3]
    g12 = A[1, 0] * A[2, 0] + A[1, 1] * A[2, 1] + A[1, 2] * A[2, 2] + A[1, 3] * A[2, 3]
    g22 = A[2, 0] * A[2, 0] + A[2, 1] * A[2, 1] + A[2, 2] * A[2, 2] + A[2, 3] * A[2, 3]
    a00 = g11 * g22 - g12 * g12
    a01 = g02 * g12 - g01 * g22
    a02 = g01 * g12 - g02 * g11
    a11 = g00 * g22 - g02 * g02
    a12 = g01 * g02 - g00 * g12
    a22 = g00 * g11 - g01 * g01
    det = g00 * a00 + g01 * a01 + g02 * a02
    if not (full_rank and det != 0):
        det = 1.0
    y0 = (a00 * r0 + a01 * r1 + a02 * r2) / det
    y1 = (a01 * r0 + a11 * r1 + a12 * r2) / det
    y2 = (a02 * r0 + a12 * r1 + a22 * r2) / det
    part = np.empty(4)
    for j in range(4):
        part[j] = A[0, j] * y0 + A[1, j] * y1 + A[2, j] * y2
    along = part[0] * null[0] + part[1] * null[1] + part[2] * null[2] + part[3] * null[3]
    for j in range(4):
        part[j] -= along * null[j]

    tolerance = FEASIBILITY_RTOL * (1.0 + (abs(high) if isfinite(high) else 0.0))
    lam_lo = -INF
    lam_hi = INF
    fixed_ok = True
    for j in range(4):
        if abs(null[j]) > 1e-13:
            to_lower = (low - part[j]) / null[j]
            to_upper = (high - part[j]) / null[j]
            if null[j] > 0:
                lam_lo = fmax(lam_lo, to_lower)
                lam_hi = fmin(lam_hi, to_upper)
            else:
                lam_lo = fmax(lam_lo, to_upper)
                lam_hi = fmin(lam_hi, to_lower)
        elif not (part[j] >= low - tolerance and part[j] <= high + tolerance):
            fixed_ok = False
    feasible = full_rank and fixed_ok and lam_lo <= lam_hi + tolerance
    if lam_lo > lam_hi:
        middle = 0.5 * (lam_lo + lam_hi)
        lam_lo = middle
        lam_hi = middle
    # least norm on the segment: the stationary point of 1/2 |x_p + lambda n|^2, clipped
    curvature = null[0] * null[0] + null[1] * null[1] + null[2] * null[2] + null[3] * null[3]
    slope_q = null[0] * part[0] + null[1] * part[1] + null[2] * part[2] + null[3] * part[3]
    lam_q = -slope_q / curvature if curvature > 0 else 0.0
    lam_q = clip(lam_q, lam_lo, lam_hi)
    if lp:
        slope = null[0] + null[1] + null[2] + null[3]
        span = lam_hi - lam_lo
        bounded = isfinite(span)
        reach = fmax(abs(lam_lo), abs(lam_hi)) if bounded else 0.0
        objective = abs(part[0] + part[1] + part[2] + part[3]) + (
            abs(null[0]) + abs(null[1]) + abs(null[2]) + abs(null[3])
        ) * reach
        tie = bounded and abs(slope) * span <= TIE_RTOL * (1.0 + objective)
        end = lam_lo if slope > 0 else lam_hi
        lam = lam_q if (tie or not isfinite(end)) else end
    else:
        lam = lam_q
    if not feasible:
        lam = 0.0
    for j in range(4):
        x[j] = clip(part[j] + lam * null[j], low, high) if feasible else NAN
    if not full_rank:
        return INVALID
    return OK if feasible else INFEASIBLE


@jit
def _geometry(
    pose: FloatArray,
    anchors: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    dz: FloatArray,
    chord: FloatArray,
    d: FloatArray,
) -> bool:
    """``geometry.cable_geometry`` for one pose; returns ``valid``."""
    finite = isfinite(pose[0]) and isfinite(pose[1]) and isfinite(pose[2])
    px = pose[0] if finite else 0.0
    py = pose[1] if finite else 0.0
    pz = pose[2] if finite else 0.0
    valid = finite
    for i in range(anchors.shape[0]):
        dx[i] = anchors[i, 0] - px
        dy[i] = anchors[i, 1] - py
        dz[i] = anchors[i, 2] - pz
        horizontal2 = dx[i] * dx[i] + dy[i] * dy[i]
        chord[i] = math.sqrt(horizontal2 + dz[i] * dz[i])
        d[i] = math.sqrt(horizontal2)
        if not chord[i] > ANCHOR_CLEARANCE:
            valid = False
    return valid


@jit
def solve(
    poses: FloatArray,
    anchors: FloatArray,
    w: FloatArray,
    inv_ea: FloatArray,
    wrench: FloatArray,
    low: float,
    high: float,
    lp: bool,
    mode: int,
    tau_given: FloatArray,
    status_given: np.ndarray,
    residual_given: FloatArray,
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """Inverse kinematics of n poses: status codes (n,), the (8, n, m) planes of PLANES and the
    residual force (n,). Tensions from :func:`tension_four` when ``tau_given`` has no rows,
    else the given tensions, statuses and residuals of the straight model."""
    n = poses.shape[0]
    m = anchors.shape[0]
    given = tau_given.shape[0] == n and n > 0
    status = np.empty(n, dtype=np.int8)
    out = np.full((8, n, m), NAN)
    residual_out = np.full(n, NAN)
    dx = np.empty(m)
    dy = np.empty(m)
    dz = np.empty(m)
    chord = np.empty(m)
    d = np.empty(m)
    A = np.empty((3, 4))
    tau = np.empty(m)
    H = np.empty(m)
    V = np.empty(m)
    L0 = np.empty(m)
    r0, r1, r2 = -wrench[0], -wrench[1], -wrench[2]
    for p in range(n):
        valid = _geometry(poses[p], anchors, dx, dy, dz, chord, d)
        # -- the straight model's tensions
        if given:
            code = status_given[p]
            for i in range(m):
                tau[i] = tau_given[p, i]
            tension_residual = residual_given[p]
        else:
            for j in range(4):
                inv_chord = 1.0 / (chord[j] if chord[j] > 0 else INF)
                A[0, j] = dx[j] * inv_chord
                A[1, j] = dy[j] * inv_chord
                A[2, j] = dz[j] * inv_chord
            code = tension_four(A, r0, r1, r2, low, high, lp, tau)
            if not valid:
                code = INVALID
                for j in range(4):
                    tau[j] = NAN
            f0 = A[0, 0] * tau[0] + A[0, 1] * tau[1] + A[0, 2] * tau[2] + A[0, 3] * tau[3]
            f1 = A[1, 0] * tau[0] + A[1, 1] * tau[1] + A[1, 2] * tau[2] + A[1, 3] * tau[3]
            f2 = A[2, 0] * tau[0] + A[2, 1] * tau[1] + A[2, 2] * tau[2] + A[2, 3] * tau[3]
            f0 += wrench[0]
            f1 += wrench[1]
            f2 += wrench[2]
            tension_residual = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if mode != DECOUPLED:
            # cdpr.statics._straight
            status[p] = code
            if code != OK:
                continue
            for i in range(m):
                t = tau[i]
                c = chord[i]
                safe = c if c > 0 else 1.0
                out[0, p, i] = c
                length = c / (1.0 + t * inv_ea[i]) if mode == STRETCHED else c
                out[1, p, i] = length if isfinite(t) else NAN
                out[2, p, i] = out[1, p, i] - c
                out[3, p, i] = 0.0 if isfinite(t) else NAN
                out[4, p, i] = t * (d[i] / safe)
                out[5, p, i] = t * (dz[i] / safe)
                out[6, p, i] = t
                out[7, p, i] = t
            residual_out[p] = tension_residual
            continue
        # -- cdpr.statics._decoupled_cables: each cable keeps its horizontal force
        if code == OK:
            for i in range(m):
                t = tau[i]
                H[i] = t * d[i] / chord[i]
                sloped = d[i] > VERTICAL_SPAN
                Vi, Li, ok = solve_given_horizontal(
                    H[i] if (sloped and H[i] > 0) else 1.0,
                    d[i] if sloped else 1.0,
                    dz[i],
                    w[i],
                    inv_ea[i],
                )
                converged = (ok and H[i] > 0) or not sloped
                if not sloped:
                    Li = vertical_cable_length(t, dz[i], w[i], inv_ea[i])
                    Vi = t + w[i] * Li
                if w[i] == 0:
                    Li = chord[i] / (1.0 + t * inv_ea[i])
                    Vi = t * dz[i] / chord[i]
                    converged = True
                V[i] = Vi
                L0[i] = Li
                if not converged:
                    code = NOT_CONVERGED
        status[p] = code
        if code != OK:
            continue
        # -- cdpr.statics._from_catenary and _assemble
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for i in range(m):
            effector = V[i] - w[i] * L0[i]
            pull = H[i] / (d[i] if d[i] > 0 else INF)
            fx += pull * dx[i]
            fy += pull * dy[i]
            fz += effector
            out[0, p, i] = chord[i]
            out[1, p, i] = L0[i]
            out[2, p, i] = L0[i] - chord[i]
            out[3, p, i] = max_deflection(H[i], V[i], L0[i], d[i], dz[i], w[i], inv_ea[i])
            out[4, p, i] = H[i]
            out[5, p, i] = V[i]
            out[6, p, i] = math.sqrt(H[i] * H[i] + V[i] * V[i])
            out[7, p, i] = math.sqrt(H[i] * H[i] + effector * effector)
        fx += wrench[0]
        fy += wrench[1]
        fz += wrench[2]
        residual_out[p] = math.sqrt(fx * fx + fy * fy + fz * fz)
    return status, out, residual_out


class Parameters:
    """A robot's arrays as the kernels take them, computed once per robot."""

    __slots__ = ("anchors", "high", "inv_ea", "low", "m", "massless", "w", "wrench")

    def __init__(self, robot: Robot) -> None:
        self.anchors = np.ascontiguousarray(robot.anchors, dtype=np.float64)
        self.w = np.ascontiguousarray(robot.weight_per_length, dtype=np.float64)
        self.inv_ea = np.ascontiguousarray(robot.inverse_stiffness, dtype=np.float64)
        self.wrench = np.ascontiguousarray(robot.wrench, dtype=np.float64)
        self.low, self.high = (float(x) for x in robot.tension_limits)
        self.m = int(self.anchors.shape[0])
        self.massless = not bool(np.any(self.w > 0))


_KEY = "_compiled_parameters"


def parameters(robot: Robot) -> Parameters:
    """The robot's :class:`Parameters`, kept on the (immutable) robot after the first call."""
    found = robot.__dict__.get(_KEY)
    if found is None:
        found = Parameters(robot)
        object.__setattr__(robot, _KEY, found)
    return found


_NO_TAU = np.empty((0, 0))
_NO_STATUS = np.empty(0, dtype=np.int8)
_NO_RESIDUAL = np.empty(0)


def inverse_kinematics(robot: Robot, points: FloatArray, options: IKOptions) -> IKResult | None:
    """:func:`cdpr.statics._inverse_kinematics` compiled, or None where it does not apply."""
    from cdpr.statics import IKResult

    prm = parameters(robot)
    if options.cable_model == "straight":
        mode = STRAIGHT
    elif prm.massless:
        mode = STRETCHED
    elif options.statics == "decoupled":
        mode = DECOUPLED
    else:
        return None
    method = options.method
    poses = points if points.flags.c_contiguous else np.ascontiguousarray(points)
    if prm.m == 4 and not method.pott_closed_form:
        tau, codes, residual = _NO_TAU, _NO_STATUS, _NO_RESIDUAL
    else:
        from cdpr.geometry import cable_geometry
        from cdpr.tension import distribute_on

        result = distribute_on(robot, cable_geometry(robot, poses), method)
        tau = np.ascontiguousarray(result.tensions)
        codes = _codes(result.status)
        residual = np.ascontiguousarray(result.residual)
    status, planes, residual_force = solve(
        poses,
        prm.anchors,
        prm.w,
        prm.inv_ea,
        prm.wrench,
        prm.low,
        prm.high,
        method.linear,
        mode,
        tau,
        codes,
        residual,
    )
    return IKResult(
        poses,
        STATUS_NAMES[status],
        planes[0],
        planes[1],
        planes[2],
        planes[3],
        planes[4],
        planes[5],
        planes[6],
        planes[7],
        residual_force,
    )


def _codes(status: np.ndarray) -> np.ndarray:
    """Status codes of a str status array."""
    codes = np.zeros(status.shape[0], dtype=np.int8)
    for code, name in enumerate(STATUS_NAMES):
        codes[status == name] = code
    return codes


def warm() -> None:
    """Compile (or load) :func:`solve` for the argument types the wrapper passes."""
    anchors = np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0], [1.0, -1.0, 1.0]])
    ones = np.ones(4)
    wrench = np.array([0.0, 0.0, -1.0])
    solve(
        np.zeros((1, 3)), anchors, ones, ones, wrench, 0.0, 10.0, True, DECOUPLED,
        _NO_TAU, _NO_STATUS, _NO_RESIDUAL,
    )  # fmt: skip
