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

from cdpr.bounded.problem import FEASIBILITY_RTOL, SINGULAR_RTOL, TIE_RTOL
from cdpr.compiled._jit import c_array, jit, kept_on
from cdpr.compiled.catenary import (
    INF,
    NAN,
    clip,
    fmax,
    fmin,
    inextensible_given_horizontal,
    isfinite,
    max_deflection,
    newton_given_horizontal_batch,
    vertical_cable_length,
)
from cdpr.compiled.linalg import det3
from cdpr.geometry import ANCHOR_CLEARANCE, VERTICAL_SPAN
from cdpr.ik_result import IK_CABLE_COLUMNS, IKResult
from cdpr.status import IK_STATUSES, STATUS_DTYPE
from cdpr.types import FloatArray

if TYPE_CHECKING:
    from cdpr.options import IKOptions
    from cdpr.robot import Robot

# Status codes of the kernels, indices into STATUS_NAMES (the order of cdpr.status.IK_STATUSES).
OK, INFEASIBLE, INVALID, NOT_CONVERGED = 0, 1, 2, 3
STATUS_NAMES = np.array(IK_STATUSES, dtype=STATUS_DTYPE)

# Modes of the cable stage.
DECOUPLED, STRAIGHT, STRETCHED = 0, 1, 2
# Output planes of the (10, n, m) result array, in IKResult's order of its (n, m) fields.
PLANES = IK_CABLE_COLUMNS


@jit
def tension_four(
    A: FloatArray,
    r0: float,
    r1: float,
    r2: float,
    low: float,
    high: float,
    lp: bool,
    x: FloatArray,
    null: FloatArray,
    part: FloatArray,
) -> int:
    """``segment.solve_redundancy_one_rows`` for one pose of the straight model: A (3, 4), the
    load r, limits [low, high] for every cable, the least sum (``lp``, ties by least norm) or
    the least norm. Writes x (4,) (NaN unless ok); returns the status code. ``null`` and
    ``part`` (4,) are scratch space."""
    null[0] = det3(A[0, 1], A[1, 1], A[2, 1], A[0, 2], A[1, 2], A[2, 2], A[0, 3], A[1, 3], A[2, 3])
    null[1] = -det3(A[0, 0], A[1, 0], A[2, 0], A[0, 2], A[1, 2], A[2, 2], A[0, 3], A[1, 3], A[2, 3])
    null[2] = det3(A[0, 0], A[1, 0], A[2, 0], A[0, 1], A[1, 1], A[2, 1], A[0, 3], A[1, 3], A[2, 3])
    null[3] = -det3(A[0, 0], A[1, 0], A[2, 0], A[0, 1], A[1, 1], A[2, 1], A[0, 2], A[1, 2], A[2, 2])
    largest = NAN
    for j in range(4):
        column = A[0, j] * A[0, j] + A[1, j] * A[1, j] + A[2, j] * A[2, j]
        largest = column if j == 0 else fmax(largest, column)
    scale = largest**1.5
    length = math.sqrt(
        null[0] * null[0] + null[1] * null[1] + null[2] * null[2] + null[3] * null[3]
    )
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
        objective = (
            abs(part[0] + part[1] + part[2] + part[3])
            + (abs(null[0]) + abs(null[1]) + abs(null[2]) + abs(null[3])) * reach
        )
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
    cables: FloatArray,
    load: FloatArray,
    lp: bool,
    mode: int,
    given: bool,
    tau_given: FloatArray,
    status_given: np.ndarray,
    residual_given: FloatArray,
) -> FloatArray:
    """Inverse kinematics of n poses (n, 3) of a robot given as ``cables`` (m, 5: anchor x, y,
    z, w, 1/EA) and ``load`` (5: the wrench, the tension limits): the straight model's
    tensions by :func:`tension_four` (four cables, ``lp`` or the least norm), or, when
    ``given``, the tensions, status codes and residuals passed. Returns one buffer holding the
    (8, n, m) planes of PLANES, the residual force (n,) and the status codes (n,)."""
    n = poses.shape[0]
    m = cables.shape[0]
    anchors = cables[:, :3]
    w = cables[:, 3]
    inv_ea = cables[:, 4]
    wrench = load[:3]
    low = load[3]
    high = load[4]
    buffer = np.full(8 * n * m + 2 * n, NAN)
    out = buffer[: 8 * n * m].reshape((8, n, m))
    residual_out = buffer[8 * n * m : 8 * n * m + n]
    status = np.empty(n, dtype=np.int8)
    # per pose and cable: the geometry, then H, V, L0 and whether the catenary converged
    dx = np.empty((n, m))
    dy = np.empty((n, m))
    dz = np.empty((n, m))
    chord = np.empty((n, m))
    d = np.empty((n, m))
    tau = np.empty((n, m))
    H = np.empty((n, m))
    V = np.empty((n, m))
    L0 = np.empty((n, m))
    converged = np.empty((n, m), dtype=np.bool_)
    A = np.empty((3, 4))
    null = np.empty(4)
    part = np.empty(4)
    r0, r1, r2 = -wrench[0], -wrench[1], -wrench[2]
    elastic = 0
    for p in range(n):
        valid = _geometry(poses[p], anchors, dx[p], dy[p], dz[p], chord[p], d[p])
        # -- the straight model's tensions (cdpr.tension._distribute_four)
        if given:
            code = status_given[p]
            for i in range(m):
                tau[p, i] = tau_given[p, i]
            tension_residual = residual_given[p]
        else:
            for j in range(4):
                inv_chord = 1.0 / (chord[p, j] if chord[p, j] > 0 else INF)
                A[0, j] = dx[p, j] * inv_chord
                A[1, j] = dy[p, j] * inv_chord
                A[2, j] = dz[p, j] * inv_chord
            t = tau[p]
            code = tension_four(A, r0, r1, r2, low, high, lp, t, null, part)
            if not valid:
                code = INVALID
                for j in range(4):
                    t[j] = NAN
            f0 = A[0, 0] * t[0] + A[0, 1] * t[1] + A[0, 2] * t[2] + A[0, 3] * t[3]
            f1 = A[1, 0] * t[0] + A[1, 1] * t[1] + A[1, 2] * t[2] + A[1, 3] * t[3]
            f2 = A[2, 0] * t[0] + A[2, 1] * t[1] + A[2, 2] * t[2] + A[2, 3] * t[3]
            f0 += wrench[0]
            f1 += wrench[1]
            f2 += wrench[2]
            tension_residual = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        status[p] = code
        if mode != DECOUPLED:
            # cdpr.statics._straight
            if code != OK:
                continue
            for i in range(m):
                t_i = tau[p, i]
                c = chord[p, i]
                safe = c if c > 0 else 1.0
                out[0, p, i] = c
                length = c / (1.0 + t_i * inv_ea[i]) if mode == STRETCHED else c
                out[1, p, i] = length if isfinite(t_i) else NAN
                out[2, p, i] = out[1, p, i] - c
                out[3, p, i] = 0.0 if isfinite(t_i) else NAN
                out[4, p, i] = t_i * (d[p, i] / safe)
                out[5, p, i] = t_i * (dz[p, i] / safe)
                out[6, p, i] = t_i
                out[7, p, i] = t_i
            residual_out[p] = tension_residual
            continue
        if code != OK:
            continue
        # -- cdpr.statics._decoupled_cables: each cable keeps its horizontal force; the
        # inextensible catenary here, the elastic ones' Newton below for all poses together
        for i in range(m):
            H[p, i] = tau[p, i] * d[p, i] / chord[p, i]
            sloped = d[p, i] > VERTICAL_SPAN
            H_in = H[p, i] if (sloped and H[p, i] > 0) else 1.0
            d_in = d[p, i] if sloped else 1.0
            V[p, i], L0[p, i] = inextensible_given_horizontal(H_in, d_in, dz[p, i], w[i])
            converged[p, i] = isfinite(V[p, i]) and isfinite(L0[p, i])
            if inv_ea[i] > 0:
                elastic += 1
    if elastic:
        _elastic_cables(status, d, dz, H, V, L0, converged, w, inv_ea, elastic)
    if mode != DECOUPLED:
        buffer[8 * n * m + n :] = status
        return buffer
    for p in range(n):
        if status[p] != OK:
            continue
        code = OK
        for i in range(m):
            sloped = d[p, i] > VERTICAL_SPAN
            ok = (converged[p, i] and H[p, i] > 0) or not sloped
            if not sloped:
                L0[p, i] = vertical_cable_length(tau[p, i], dz[p, i], w[i], inv_ea[i])
                V[p, i] = tau[p, i] + w[i] * L0[p, i]
            if w[i] == 0:
                L0[p, i] = chord[p, i] / (1.0 + tau[p, i] * inv_ea[i])
                V[p, i] = tau[p, i] * dz[p, i] / chord[p, i]
                ok = True
            if not ok:
                code = NOT_CONVERGED
        status[p] = code
        if code != OK:
            continue
        # -- cdpr.statics._from_catenary and _assemble
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for i in range(m):
            Hi, Vi, Li, di = H[p, i], V[p, i], L0[p, i], d[p, i]
            effector = Vi - w[i] * Li
            pull = Hi / (di if di > 0 else INF)
            fx += pull * dx[p, i]
            fy += pull * dy[p, i]
            fz += effector
            out[0, p, i] = chord[p, i]
            out[1, p, i] = Li
            out[2, p, i] = Li - chord[p, i]
            out[3, p, i] = max_deflection(Hi, Vi, Li, di, dz[p, i], w[i], inv_ea[i])
            out[4, p, i] = Hi
            out[5, p, i] = Vi
            out[6, p, i] = math.sqrt(Hi * Hi + Vi * Vi)
            out[7, p, i] = math.sqrt(Hi * Hi + effector * effector)
        fx += wrench[0]
        fy += wrench[1]
        fz += wrench[2]
        residual_out[p] = math.sqrt(fx * fx + fy * fy + fz * fz)
    buffer[8 * n * m + n :] = status
    return buffer


@jit
def _elastic_cables(
    status: np.ndarray,
    d: FloatArray,
    dz: FloatArray,
    H: FloatArray,
    V: FloatArray,
    L0: FloatArray,
    converged: np.ndarray,
    w: FloatArray,
    inv_ea: FloatArray,
    count: int,
) -> None:
    """``catenary._solve_given_horizontal``'s elastic branch for every elastic cable of the ok
    poses at once (the reference's batch), from the inextensible (V, L0) in place."""
    n, m = H.shape
    index = np.empty(count, dtype=np.int64)
    Hs = np.empty(count)
    ds = np.empty(count)
    hs = np.empty(count)
    ws = np.empty(count)
    es = np.empty(count)
    Vs = np.empty(count)
    Ls = np.empty(count)
    ok = np.empty(count, dtype=np.bool_)
    k = 0
    for p in range(n):
        if status[p] != OK:
            continue
        for i in range(m):
            if not inv_ea[i] > 0:
                continue
            sloped = d[p, i] > VERTICAL_SPAN
            H_in = H[p, i] if (sloped and H[p, i] > 0) else 1.0
            d_in = d[p, i] if sloped else 1.0
            e = inv_ea[i]
            V0 = V[p, i]
            L00 = L0[p, i]
            # Start from the inextensible cable shortened by its mean stretch; a very slack
            # cable from its stretch bound.
            mean_tension = 0.5 * (math.hypot(H_in, V0) + math.hypot(H_in, V0 - w[i] * L00))
            L00 = L00 / (1.0 + mean_tension * e)
            stretch_bound = d_in / (H_in * e)
            if not isfinite(L00) or L00 > 0.5 * stretch_bound:
                L00 = 0.9 * stretch_bound
                V0 = 0.5 * w[i] * L00 + H_in * dz[p, i] / d_in
            index[k] = p * m + i
            Hs[k], ds[k], hs[k], ws[k], es[k], Vs[k], Ls[k] = H_in, d_in, dz[p, i], w[i], e, V0, L00
            k += 1
    newton_given_horizontal_batch(Hs, ds, hs, ws, es, Vs, Ls, ok)
    for j in range(count):
        p, i = index[j] // m, index[j] % m
        V[p, i] = Vs[j]
        L0[p, i] = Ls[j]
        converged[p, i] = ok[j]


class Parameters:
    """A robot's arrays as the kernels take them, computed once per robot."""

    __slots__ = ("cables", "load", "m", "massless")

    def __init__(self, robot: Robot) -> None:
        w = robot.weight_per_length
        self.cables = np.ascontiguousarray(
            np.column_stack([robot.anchors, w, robot.inverse_stiffness]), dtype=np.float64
        )
        self.load = np.ascontiguousarray(
            np.concatenate([robot.wrench, robot.tension_limits]), dtype=np.float64
        )
        self.m = int(self.cables.shape[0])
        self.massless = not bool(np.any(w > 0))


def parameters(robot: Robot) -> Parameters:
    """The robot's :class:`Parameters`, kept on the (immutable) robot after the first call."""
    return kept_on(robot, "_compiled_parameters", Parameters)


_NO_CODES = np.empty(0, dtype=np.int8)


def inverse_kinematics(robot: Robot, points: FloatArray, options: IKOptions) -> IKResult | None:
    """:func:`cdpr.statics._inverse_kinematics` compiled, or None where it does not apply."""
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
    poses = c_array(points)
    if prm.m == 4 and not method.pott_closed_form:
        buffer = solve(
            poses, prm.cables, prm.load, method.linear, mode, False, poses, _NO_CODES, prm.load
        )
    else:
        from cdpr.geometry import cable_geometry
        from cdpr.tension import distribute_on

        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            straight = distribute_on(robot, cable_geometry(robot, poses), method)
        buffer = solve(
            poses,
            prm.cables,
            prm.load,
            False,
            mode,
            True,
            c_array(straight.tensions),
            _codes(straight.status),
            c_array(straight.residual),
        )
    n, m = poses.shape[0], prm.m
    planes = buffer[: 8 * n * m].reshape(8, n, m)
    size = 8 * n * m
    codes = buffer[size + n :].astype(np.intp)
    # IKResult's fields set directly: its __init__ (a frozen dataclass's, no checks) costs
    # more than the kernel for one pose.
    result = object.__new__(IKResult)
    result.__dict__.update(
        poses=poses,
        status=STATUS_NAMES[codes],
        chord_length=planes[0],
        cable_length=planes[1],
        sag_length=planes[2],
        max_deflection=planes[3],
        horizontal_tension=planes[4],
        vertical_force=planes[5],
        tension_anchor=planes[6],
        tension_effector=planes[7],
        residual_force=buffer[size : size + n],
        residual_moment=buffer[size : size + n] * 0.0,  # a point mass: 0, NaN where not ok
    )
    return result


def _codes(status: np.ndarray) -> np.ndarray:
    """Status codes of a str status array."""
    codes = np.zeros(status.shape[0], dtype=np.int8)
    for code, name in enumerate(STATUS_NAMES):
        codes[status == name] = code
    return codes


def warm() -> None:
    """Compile (or load) the kernels for the argument types the wrapper passes."""
    anchors = np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0], [1.0, -1.0, 1.0]])
    cables = np.column_stack([anchors, np.ones(4), np.zeros(4)])
    load = np.array([0.0, 0.0, -1.0, 0.0, 10.0])
    poses = np.zeros((1, 3))
    solve(poses, cables, load, True, DECOUPLED, False, poses, _NO_CODES, load)
