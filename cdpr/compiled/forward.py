"""Forward kinematics of sagging cables, row by row: the compiled form of the start and the
Newton solve of :mod:`cdpr.forward` (:mod:`~cdpr.forward.straight`, :mod:`~cdpr.forward.start`,
:mod:`~cdpr.forward.newton`) (``straight_pose`` from the trilateration,
``first_order_start`` with the four-cable compatible tensions, ``catenary_newton``).

Rows are independent in the reference too (each has its own convergence test and polishing
step), so each row here takes the reference's iterations. What Newton does not settle goes to
:func:`cdpr.forward.globalised.settle` as before (numpy: rare, and its cost is its iterations).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from cdpr.compiled._jit import c_array, jit, kept_on
from cdpr.compiled.catenary import (
    INF,
    NAN,
    closure_given_length,
    fmax,
    fmin,
    inextensible_given_horizontal,
    isfinite,
)
from cdpr.compiled.linalg import det3
from cdpr.forward.newton import (
    CLOSURE_RTOL,
    FORCE_RTOL,
    MAX_MOVE,
    NEWTON_MAX_ITER,
    NewtonResult,
)
from cdpr.forward.start import BRACKET_NODES, BRACKET_REFINEMENTS
from cdpr.robot import Robot
from cdpr.status import STATUS_NOT_CONVERGED, STATUS_OK
from cdpr.types import FloatArray

if TYPE_CHECKING:
    from cdpr.forward.result import FKResult

EPS = float(np.finfo(float).eps)


@jit
def _chords(
    anchors: FloatArray,
    P: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    dz: FloatArray,
    chord: FloatArray,
    d: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
) -> None:
    """``cdpr.forward.chords.chords`` for one pose."""
    for i in range(anchors.shape[0]):
        dx[i] = anchors[i, 0] - P[0]
        dy[i] = anchors[i, 1] - P[1]
        dz[i] = anchors[i, 2] - P[2]
        d[i] = math.sqrt(dx[i] * dx[i] + dy[i] * dy[i])
        safe = d[i] if d[i] > 0 else INF
        chord[i] = math.sqrt(d[i] * d[i] + dz[i] * dz[i])
        ex[i] = dx[i] / safe
        ey[i] = dy[i] / safe


@jit
def _solve3(
    s00: float,
    s01: float,
    s02: float,
    s11: float,
    s12: float,
    s22: float,
    r0: float,
    r1: float,
    r2: float,
    x: FloatArray,
) -> None:
    """``cdpr.linalg.solve_symmetric3`` for one matrix: x (3,), NaN where det is 0."""
    a00 = s11 * s22 - s12 * s12
    a01 = s02 * s12 - s01 * s22
    a02 = s01 * s12 - s02 * s11
    a11 = s00 * s22 - s02 * s02
    a12 = s01 * s02 - s00 * s12
    a22 = s00 * s11 - s01 * s01
    det = s00 * a00 + s01 * a01 + s02 * a02
    inv = 1.0 / (det if det != 0 else NAN)
    x[0] = (a00 * r0 + a01 * r1 + a02 * r2) * inv
    x[1] = (a01 * r0 + a11 * r1 + a12 * r2) * inv
    x[2] = (a02 * r0 + a12 * r1 + a22 * r2) * inv


@jit
def _straight_pose(
    L0: FloatArray,
    anchors: FloatArray,
    trilateration: FloatArray,
    plane: FloatArray,
    tolerance: float,
    P: FloatArray,
    scratch: FloatArray,
) -> None:
    """``cdpr.forward.straight.straight_pose`` (from ``trilateration``) for one row, into P (3,).

    ``trilateration``: (3 + 3 + m) the anchors' centre, the normal, then |A_i|^2 - mean;
    ``plane``: (3, m) the linear map, with ``trilateration``'s flags in ``plane_flags``."""
    m = anchors.shape[0]
    dx = scratch[0]
    dy = scratch[1]
    dz = scratch[2]
    chord = scratch[3]
    d = scratch[4]
    ex = scratch[5]
    ey = scratch[6]
    res = scratch[7]
    # -- trilateration
    mean_l2 = 0.0
    for i in range(m):
        mean_l2 += L0[i] * L0[i]
    mean_l2 /= m
    for j in range(3):
        P[j] = 0.0
    for i in range(m):
        rhs = 0.5 * (trilateration[6 + i] - L0[i] * L0[i] + mean_l2)
        for j in range(3):
            P[j] += rhs * plane[j, i]
    if trilateration[m + 6] != 0.0:  # coplanar anchors: the mirror point on the load's side
        centre = trilateration[0:3]
        normal = trilateration[3:6]
        along = 0.0
        offset2 = 0.0
        for j in range(3):
            offset = P[j] - centre[j]
            along += offset * normal[j]
            offset2 += offset * offset
        radius2 = mean_l2 - trilateration[m + 7]
        depth = math.sqrt(fmax(radius2 - (offset2 - along * along), 0.0))
        shift = trilateration[m + 6] * depth - along
        for j in range(3):
            P[j] += shift * normal[j]
    # -- Gauss-Newton on |A_i - P| = L0_i, halving a step that raises the sum of squares
    cost = INF
    step = np.zeros(3)
    move = np.empty(3)
    for _ in range(60):
        _chords(anchors, P, dx, dy, dz, chord, d, ex, ey)
        new_cost = 0.0
        for i in range(m):
            res[i] = chord[i] - L0[i]
            new_cost += res[i] * res[i]
        if new_cost > cost * (1.0 + 1e-12) + 1e-300:
            for j in range(3):
                step[j] *= 0.5
                P[j] -= step[j]
            if math.sqrt(step[0] ** 2 + step[1] ** 2 + step[2] ** 2) <= tolerance:
                return
            continue
        cost = new_cost
        g0 = g1 = g2 = 0.0
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        for i in range(m):
            ux, uy, uz = dx[i] / chord[i], dy[i] / chord[i], dz[i] / chord[i]
            g0 += ux * res[i]
            g1 += uy * res[i]
            g2 += uz * res[i]
            s00 += ux * ux
            s01 += ux * uy
            s02 += ux * uz
            s11 += uy * uy
            s12 += uy * uz
            s22 += uz * uz
        _solve3(s00, s01, s02, s11, s12, s22, g0, g1, g2, move)
        for j in range(3):
            if not isfinite(move[j]):
                move[j] = 0.0
            step[j] = move[j]
            P[j] += move[j]
        if math.sqrt(move[0] * move[0] + move[1] * move[1] + move[2] * move[2]) <= tolerance:
            return


@jit
def _gap(
    lam: float,
    tp: FloatArray,
    null: FloatArray,
    bending: FloatArray,
    stretch: FloatArray,
    residual: FloatArray,
) -> float:
    total = 0.0
    for i in range(tp.shape[0]):
        tau = tp[i] + lam * null[i]
        total += (bending[i] / (tau * tau) - stretch[i] * tau + residual[i]) * null[i]
    return total


@jit
def _compatible_tensions(
    u: FloatArray,
    tau: FloatArray,
    residual: FloatArray,
    chord: FloatArray,
    d: FloatArray,
    w: FloatArray,
    inv_ea: FloatArray,
    nodes: FloatArray,
) -> None:
    """``cdpr.forward.start._compatible_tensions`` for one row of four cables, tau in place."""
    null = np.empty(4)
    for slot, (i, j, q) in enumerate(((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))):
        minor = det3(
            u[0, i], u[1, i], u[2, i], u[0, j], u[1, j], u[2, j], u[0, q], u[1, q], u[2, q]
        )
        null[slot] = minor if slot % 2 == 0 else -minor
    length = math.sqrt(null[0] ** 2 + null[1] ** 2 + null[2] ** 2 + null[3] ** 2)
    low = -INF
    high = INF
    for i in range(4):
        null[i] /= length
        to_zero = -tau[i] / null[i]
        if null[i] > 0:
            low = fmax(low, to_zero)
        elif null[i] < 0:
            high = fmin(high, to_zero)
    if not (isfinite(low) and isfinite(high) and low < high):
        return
    bending = np.empty(4)
    stretch = np.empty(4)
    for i in range(4):
        bending[i] = (w[i] * d[i]) ** 2 * chord[i] / 24.0
        stretch[i] = chord[i] * inv_ea[i]
    width = high - low
    found = False
    a = b = fa = fb = 0.0
    previous = 0.0
    for node in range(BRACKET_NODES):
        lam = low + width * nodes[node]
        value = _gap(lam, tau, null, bending, stretch, residual)
        if node > 0 and not found and previous > 0 and value <= 0:
            found = True
            a, fa = low + width * nodes[node - 1], previous
            b, fb = lam, value
        previous = value
    if not found:  # argmax of no fall: the first interval (its root is then not taken)
        a = low + width * nodes[0]
        b = low + width * nodes[1]
        fa = _gap(a, tau, null, bending, stretch, residual)
        fb = _gap(b, tau, null, bending, stretch, residual)
    side = 0
    for _ in range(BRACKET_REFINEMENTS):
        xr = b - fb * (b - a) / (fb - fa)
        fx = _gap(xr, tau, null, bending, stretch, residual)
        right = fx <= 0
        if right and side == 1:
            fa = 0.5 * fa
        if not right and side == -1:
            fb = 0.5 * fb
        if right:
            b, fb = xr, fx
        else:
            a, fa = xr, fx
        side = 1 if right else -1
    root = 0.5 * (a + b) if fb == fa else b - fb * (b - a) / (fb - fa)
    if not (found and isfinite(root)):
        return
    for i in range(4):
        if not tau[i] + root * null[i] > 0:
            return
    for i in range(4):
        tau[i] = tau[i] + root * null[i]


@jit
def _least_norm(
    wrench: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    dz: FloatArray,
    chord: FloatArray,
    u: FloatArray,
    tau: FloatArray,
    gram: FloatArray,
) -> None:
    """``cdpr.forward.chords.least_norm_tensions`` for one pose: u (3, m), tau (m,), gram (6,)."""
    m = dx.shape[0]
    for i in range(m):
        u[0, i] = dx[i] / chord[i]
        u[1, i] = dy[i] / chord[i]
        u[2, i] = dz[i] / chord[i]
    for slot, (a, b) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        total = 0.0
        for i in range(m):
            total += u[a, i] * u[b, i]
        gram[slot] = total
    y = np.empty(3)
    _solve3(gram[0], gram[1], gram[2], gram[3], gram[4], gram[5], -wrench[0], -wrench[1],
            -wrench[2], y)  # fmt: skip
    for i in range(m):
        tau[i] = u[0, i] * y[0] + u[1, i] * y[1] + u[2, i] * y[2]


@jit
def _first_order_start(
    L0: FloatArray,
    anchors: FloatArray,
    w: FloatArray,
    inv_ea: FloatArray,
    wrench: FloatArray,
    load_norm: float,
    nodes: FloatArray,
    P: FloatArray,
    H: FloatArray,
    V: FloatArray,
    scratch: FloatArray,
) -> None:
    """``cdpr.forward.start.first_order_start`` for one row: P (3,) moved in place, H and V."""
    m = anchors.shape[0]
    dx = scratch[0]
    dy = scratch[1]
    dz = scratch[2]
    chord = scratch[3]
    d = scratch[4]
    ex = scratch[5]
    ey = scratch[6]
    residual = scratch[7]
    tau = scratch[8]
    sag = scratch[9]
    u = np.empty((3, m))
    gram = np.empty(6)
    _chords(anchors, P, dx, dy, dz, chord, d, ex, ey)
    _least_norm(wrench, dx, dy, dz, chord, u, tau, gram)
    weight = 0.0
    for i in range(m):
        residual[i] = chord[i] - L0[i]
        weight += w[i] * L0[i]
    floor = 0.1 * (load_norm + weight) / m
    if m == 4:
        _compatible_tensions(u, tau, residual, chord, d, w, inv_ea, nodes)
    for i in range(m):
        tau[i] = fmax(tau[i], floor) if isfinite(tau[i]) else floor
        Hs = fmax(tau[i], 1e-300) * d[i] / chord[i]
        _, length = inextensible_given_horizontal(Hs, d[i] if d[i] > 0 else 1e-300, dz[i], w[i])
        sag[i] = length / (1.0 + tau[i] * inv_ea[i]) - chord[i]
    r = np.zeros(3)
    for j in range(3):
        total = 0.0
        for i in range(m):
            total += u[j, i] * (residual[i] + sag[i])
        r[j] = total
    move = np.empty(3)
    _solve3(gram[0], gram[1], gram[2], gram[3], gram[4], gram[5], r[0], r[1], r[2], move)
    length = math.sqrt(move[0] * move[0] + move[1] * move[1] + move[2] * move[2])
    shortest = chord[0]
    for i in range(1, m):
        shortest = fmin(shortest, chord[i])
    limit = MAX_MOVE * shortest
    factor = fmin(1.0, limit / fmax(length, 1e-300)) if isfinite(length) else 0.0
    for j in range(3):
        P[j] = P[j] + move[j] * factor
    _chords(anchors, P, dx, dy, dz, chord, d, ex, ey)
    for i in range(m):
        H[i] = tau[i] * d[i] / chord[i]
        Vi, _ = inextensible_given_horizontal(H[i], d[i] if d[i] > 0 else 1.0, dz[i], w[i])
        V[i] = Vi if isfinite(Vi) else tau[i] * dz[i] / chord[i] + w[i] * L0[i]


@jit
def _newton(
    L0: FloatArray,
    anchors: FloatArray,
    w: FloatArray,
    inv_ea: FloatArray,
    wrench: FloatArray,
    load: float,
    anchor_size: float,
    P: FloatArray,
    H: FloatArray,
    V: FloatArray,
    final: FloatArray,
    final_force: FloatArray,
    scratch: FloatArray,
) -> tuple[bool, int, float]:
    """``cdpr.forward.newton.catenary_newton`` for one row, (P, H, V) in place; returns (converged,
    iterations, force floor) and, when converged, fills final (3, m) with the closure
    residuals and effector forces and final_force (3,)."""
    m = anchors.shape[0]
    dx = scratch[0]
    dy = scratch[1]
    dz = scratch[2]
    chord = scratch[3]
    d = scratch[4]
    ex = scratch[5]
    ey = scratch[6]
    f1 = scratch[7]
    f2 = scratch[8]
    khh = scratch[9]
    khv = scratch[10]
    kvv = scratch[11]
    eff = scratch[12]
    sh = scratch[13]
    sv = scratch[14]
    polishing = False
    iterations = 0
    step_p = np.empty(3)
    for _ in range(NEWTON_MAX_ITER + 1):
        # -- linearise
        _chords(anchors, P, dx, dy, dz, chord, d, ex, ey)
        F0 = F1 = F2 = 0.0
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        closes = True
        tensions = 0.0
        finite_h = True
        for i in range(m):
            span_res, rise_res, sbh, sbv, rbv, effector = closure_given_length(
                H[i], V[i], L0[i], d[i], dz[i], w[i], inv_ea[i]
            )
            inv_det = 1.0 / (sbh * rbv - sbv**2)
            f1[i], f2[i], eff[i] = span_res, rise_res, effector
            khh[i] = rbv * inv_det
            khv[i] = -sbv * inv_det
            kvv[i] = sbh * inv_det
            F0 += H[i] * ex[i]
            F1 += H[i] * ey[i]
            F2 += effector
            geometric = H[i] / (d[i] if d[i] > 0 else INF)
            radial = khh[i] - geometric
            s00 += geometric + radial * ex[i] * ex[i]
            s01 += radial * (ex[i] * ey[i])
            s02 += khv[i] * ex[i]
            s11 += geometric + radial * ey[i] * ey[i]
            s12 += khv[i] * ey[i]
            s22 += kvv[i]
            if not fmax(abs(span_res), abs(rise_res)) <= CLOSURE_RTOL * (1.0 + chord[i]):
                closes = False
            tensions += math.sqrt(H[i] * H[i] + V[i] * V[i])
            if not H[i] > 0:
                finite_h = False
        F0 += wrench[0]
        F1 += wrench[1]
        F2 += wrench[2]
        force = fmax(fmax(abs(F0), abs(F1)), abs(F2))
        close = closes and force <= FORCE_RTOL * (load + tensions)
        finished = polishing
        floor = NAN
        if finished or (closes and not close):
            a00, a01, a02, a11, a12, a22 = (
                abs(s00),
                abs(s01),
                abs(s02),
                abs(s11),
                abs(s12),
                abs(s22),
            )
            norm = fmax(fmax(a00 + a01 + a02, a01 + a11 + a12), a02 + a12 + a22)
            largest = fmax(fmax(abs(P[0]), abs(P[1])), abs(P[2]))
            floor = 8.0 * EPS * (1.0 + largest + anchor_size) * norm
            close = close or (closes and force <= floor)
        if finished:
            for i in range(m):
                final[0, i] = f1[i]
                final[1, i] = f2[i]
                final[2, i] = eff[i]
            final_force[0], final_force[1], final_force[2] = F0, F1, F2
            return True, iterations, floor
        if not (isfinite(F0) and isfinite(F1) and isfinite(F2) and finite_h):
            return False, iterations, NAN
        polishing = close
        # -- the Newton step from the Schur system on P
        r0, r1, r2 = F0, F1, F2
        t0 = t1 = t2 = 0.0
        for i in range(m):
            a = khh[i] * f1[i] + khv[i] * f2[i]
            b = khv[i] * f1[i] + kvv[i] * f2[i]
            t0 += ex[i] * a
            t1 += ey[i] * a
            t2 += b
        _solve3(s00, s01, s02, s11, s12, s22, r0 - t0, r1 - t1, r2 - t2, step_p)
        shrink = NAN
        good = isfinite(step_p[0]) and isfinite(step_p[1]) and isfinite(step_p[2])
        for i in range(m):
            q1 = f1[i] + ex[i] * step_p[0] + ey[i] * step_p[1]
            q2 = f2[i] + step_p[2]
            sh[i] = -(khh[i] * q1 + khv[i] * q2)
            sv[i] = -(khv[i] * q1 + kvv[i] * q2)
            if sh[i] < -0.9 * H[i]:
                factor = -0.9 * H[i] / sh[i]
            elif sh[i] > 9.0 * H[i]:
                factor = 9.0 * H[i] / sh[i]
            else:
                factor = 1.0
            shrink = factor if i == 0 else fmin(shrink, factor)
            good = good and isfinite(sh[i]) and isfinite(sv[i])
        move = math.sqrt(step_p[0] ** 2 + step_p[1] ** 2 + step_p[2] ** 2)
        shortest = chord[0]
        for i in range(1, m):
            shortest = fmin(shortest, chord[i])
        limit = MAX_MOVE * shortest
        ratio = fmin(shrink, limit / move if move > limit else 1.0)
        if not (good and isfinite(ratio)):
            return False, iterations, NAN
        iterations += 1
        for j in range(3):
            P[j] = P[j] + ratio * step_p[j]
        for i in range(m):
            H[i] = H[i] + ratio * sh[i]
            V[i] = V[i] + ratio * sv[i]
    return False, iterations, NAN


@jit
def solve(
    L0: FloatArray,
    starts: FloatArray,
    cables: FloatArray,
    wrench: FloatArray,
    trilateration: FloatArray,
    plane: FloatArray,
    constants: FloatArray,
    nodes: FloatArray,
) -> tuple[FloatArray, FloatArray, np.ndarray, np.ndarray]:
    """The start and Newton of every row of lengths L0 (k, m); ``starts`` (k, 3) NaN where the
    straight pose is to be found. ``constants``: (START tolerance, |W|, 1 + |W|, max |A|).

    Returns the straight poses P0 (k, 3), one array (k, 3 + 6m + 4) with P, H, V, then the
    closure residuals, effector forces (NaN unless converged), the force (3) and the floor,
    the converged flags and the iteration counts."""
    k, m = L0.shape
    anchors = cables[:, :3]
    w = cables[:, 3]
    inv_ea = cables[:, 4]
    P0 = np.empty((k, 3))
    out = np.full((k, 3 + 6 * m + 4), NAN)
    converged = np.zeros(k, dtype=np.bool_)
    iterations = np.zeros(k, dtype=np.int64)
    scratch = np.empty((15, m))
    final = np.empty((3, m))
    final_force = np.empty(3)
    for p in range(k):
        row = L0[p]
        P = out[p, 0:3]
        H = out[p, 3 : 3 + m]
        V = out[p, 3 + m : 3 + 2 * m]
        if isfinite(starts[p, 0]) and isfinite(starts[p, 1]) and isfinite(starts[p, 2]):
            for j in range(3):
                P[j] = starts[p, j]
        else:
            _straight_pose(row, anchors, trilateration, plane, constants[0], P, scratch)
        for j in range(3):
            P0[p, j] = P[j]
        _first_order_start(row, anchors, w, inv_ea, wrench, constants[1], nodes, P, H, V, scratch)
        ok, count, floor = _newton(
            row, anchors, w, inv_ea, wrench, constants[2], constants[3], P, H, V, final,
            final_force, scratch,
        )  # fmt: skip
        converged[p] = ok
        iterations[p] = count
        if ok:
            for i in range(m):
                out[p, 3 + 2 * m + i] = final[0, i]
                out[p, 3 + 3 * m + i] = final[1, i]
                out[p, 3 + 4 * m + i] = final[2, i]
            for j in range(3):
                out[p, 3 + 5 * m + j] = final_force[j]
            out[p, 3 + 5 * m + 3] = floor
    return P0, out, converged, iterations


@jit
def assemble(
    lengths: FloatArray,
    rows: np.ndarray,
    ok_in: np.ndarray,
    P: FloatArray,
    H: FloatArray,
    V: FloatArray,
    span_residual: FloatArray,
    rise_residual: FloatArray,
    effector_force: FloatArray,
    force: FloatArray,
    force_floor: FloatArray,
    cables: FloatArray,
    constants: FloatArray,
) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """``forward._assemble`` for sagging cables: the rows ``rows`` of the n lengths solved (P,
    H, V and Newton's last evaluation), ``ok_in`` those whose status is ``ok``; ``constants``:
    (FORCE_TOLERANCE (1 + |W|), CLOSURE_TOLERANCE, LIMITS_RTOL (1 + tau_max), tau_min,
    tau_max).

    Returns one array (n, 3 + 7m + 1): the poses, the (n, m) fields chord_length, sag_length,
    length_residual, horizontal_tension, vertical_force, tension_anchor, tension_effector, and
    the residual force (NaN where not ok); ``within_limits`` (n,); and which of ``rows`` fail
    the equilibrium contract (their ``ok`` becomes ``not_converged``)."""
    n, m = lengths.shape
    anchors = cables[:, :3]
    w = cables[:, 3]
    out = np.full((n, 3 + 7 * m + 1), NAN)
    within = np.zeros(n, dtype=np.bool_)
    failed = np.zeros(rows.shape[0], dtype=np.bool_)
    dx = np.empty(m)
    dy = np.empty(m)
    dz = np.empty(m)
    chord = np.empty(m)
    d = np.empty(m)
    ex = np.empty(m)
    ey = np.empty(m)
    low, high = constants[3], constants[4]
    tol = constants[2]
    for q in range(rows.shape[0]):
        if not ok_in[q]:
            continue
        _chords(anchors, P[q], dx, dy, dz, chord, d, ex, ey)
        residual = math.sqrt(force[q, 0] ** 2 + force[q, 1] ** 2 + force[q, 2] ** 2)
        balanced = residual <= constants[0] + 2.0 * force_floor[q]
        for i in range(m):
            spanned = math.hypot(d[i] + span_residual[q, i], dz[i] + rise_residual[q, i])
            if not abs(chord[i] - spanned) <= constants[1] * (1.0 + chord[i]):
                balanced = False
        if not balanced:
            failed[q] = True
            continue
        p = rows[q]
        inside = True
        for j in range(3):
            out[p, j] = P[q, j]
        for i in range(m):
            Hi, Vi, Li = H[q, i], V[q, i], lengths[p, i]
            spanned = math.hypot(d[i] + span_residual[q, i], dz[i] + rise_residual[q, i])
            at_anchor = math.hypot(Hi, Vi)
            at_effector = math.hypot(Hi, Vi - w[i] * Li)
            if (Vi - w[i] * Li) < 0 and Vi > 0:
                smallest = Hi
            else:
                smallest = fmin(at_anchor, at_effector)
            largest = fmax(at_anchor, at_effector)
            if not (smallest >= low - tol and largest <= high + tol):
                inside = False
            out[p, 3 + i] = chord[i]
            out[p, 3 + m + i] = Li - chord[i]
            out[p, 3 + 2 * m + i] = chord[i] - spanned
            out[p, 3 + 3 * m + i] = Hi
            out[p, 3 + 4 * m + i] = Vi
            out[p, 3 + 5 * m + i] = at_anchor
            out[p, 3 + 6 * m + i] = math.hypot(Hi, effector_force[q, i])
        out[p, 3 + 7 * m] = residual
        within[p] = inside
    return out, within, failed


class Parameters:
    """A robot's constant arrays for :func:`solve`, computed once per robot."""

    __slots__ = (
        "assembly",
        "cables",
        "constants",
        "nodes",
        "plane",
        "trilateration",
        "weightless",
        "wrench",
    )

    def __init__(self, robot: Robot) -> None:
        from cdpr.forward.tolerances import (
            CLOSURE_TOLERANCE,
            FORCE_TOLERANCE,
            LIMITS_RTOL,
            START_RTOL,
        )

        anchors = np.asarray(robot.anchors, dtype=np.float64)
        m = anchors.shape[0]
        self.cables = np.ascontiguousarray(
            np.column_stack([anchors, robot.weight_per_length, robot.inverse_stiffness])
        )
        self.wrench = np.ascontiguousarray(robot.wrench, dtype=np.float64)
        self.weightless = not bool(np.any(self.cables[:, 3] > 0))
        # cdpr.forward.straight.trilateration's constants
        centre = anchors.mean(axis=0)
        spread = anchors - centre
        norms2 = np.sum(anchors * anchors, axis=1)
        u, sigma, vt = np.linalg.svd(spread, full_matrices=False)
        tri = np.zeros(6 + m + 2)
        tri[0:3] = centre
        tri[6 : 6 + m] = norms2 - norms2.mean()
        if sigma[2] > 0.25 * sigma[0]:
            plane = np.linalg.pinv(spread).T  # (m, 3): P = rhs @ plane
        else:
            plane = ((vt[:2].T / sigma[:2]) @ u[:, :2].T).T
            tri[3:6] = vt[2]
            tri[6 + m] = 1.0 if float(robot.wrench @ vt[2]) >= 0.0 else -1.0
            tri[7 + m] = float(np.mean(np.sum(spread * spread, axis=1)))
        self.trilateration = tri
        self.plane = np.ascontiguousarray(plane.T)  # (3, m)
        size = float(np.max(np.abs(anchors)))
        load_norm = float(np.linalg.norm(robot.wrench))
        self.constants = np.array([START_RTOL * (1.0 + size), load_norm, 1.0 + load_norm, size])
        low, high = (float(x) for x in robot.tension_limits)
        self.assembly = np.array(
            [
                FORCE_TOLERANCE * (1.0 + load_norm),
                CLOSURE_TOLERANCE,
                LIMITS_RTOL * (1.0 + high),
                low,
                high,
            ]
        )
        self.nodes = 0.5 * (1.0 - np.cos(np.pi * (np.arange(BRACKET_NODES) + 0.5) / BRACKET_NODES))


def parameters(robot: Robot) -> Parameters:
    """The robot's :class:`Parameters`, kept on the (immutable) robot after the first call."""
    return kept_on(robot, "_compiled_forward_parameters", Parameters)


def start_and_newton(
    robot: Robot, lengths: FloatArray, start: FloatArray | None
) -> tuple[FloatArray, NewtonResult]:
    """``forward._start``, ``first_order_start`` and ``catenary_newton`` of the rows of
    unstrained lengths (k, m) compiled: the straight poses P0 (k, 3) and Newton's result."""
    prm = parameters(robot)
    L0 = c_array(lengths)
    k, m = L0.shape
    starts = np.full((k, 3), np.nan) if start is None else c_array(start)
    P0, out, converged, iterations = solve(
        L0, starts, prm.cables, prm.wrench, prm.trilateration, prm.plane, prm.constants, prm.nodes
    )
    result = NewtonResult(
        P=out[:, 0:3],
        H=out[:, 3 : 3 + m],
        V=out[:, 3 + m : 3 + 2 * m],
        converged=converged,
        iterations=iterations,
        span_residual=out[:, 3 + 2 * m : 3 + 3 * m],
        rise_residual=out[:, 3 + 3 * m : 3 + 4 * m],
        effector_force=out[:, 3 + 4 * m : 3 + 5 * m],
        force=out[:, 3 + 5 * m : 3 + 5 * m + 3],
        force_floor=out[:, 3 + 5 * m + 3],
    )
    return P0, result


def assemble_result(
    robot: Robot,
    lengths: FloatArray,
    rows: np.ndarray,
    status: np.ndarray,
    P: FloatArray,
    H: FloatArray,
    V: FloatArray,
    newton: NewtonResult,
) -> FKResult:
    """``forward._assemble`` for sagging cables, compiled; ``status`` updated in place."""
    from cdpr.forward.result import FKResult

    prm = parameters(robot)
    m = lengths.shape[1]
    ok_in = status[rows] == STATUS_OK
    out, within, failed = assemble(
        c_array(lengths),
        c_array(rows, np.int64),
        ok_in,
        c_array(P),
        c_array(H),
        c_array(V),
        c_array(newton.span_residual),
        c_array(newton.rise_residual),
        c_array(newton.effector_force),
        c_array(newton.force),
        c_array(newton.force_floor),
        prm.cables,
        prm.assembly,
    )
    if failed.any():
        status[rows[failed]] = STATUS_NOT_CONVERGED
    fields = [out[:, 3 + j * m : 3 + (j + 1) * m] for j in range(7)]
    # FKResult's fields set directly, as cdpr.compiled.ik does for IKResult.
    result = object.__new__(FKResult)
    result.__dict__.update(
        poses=out[:, 0:3],
        status=status,
        cable_length=lengths,
        chord_length=fields[0],
        sag_length=fields[1],
        length_residual=fields[2],
        horizontal_tension=fields[3],
        vertical_force=fields[4],
        tension_anchor=fields[5],
        tension_effector=fields[6],
        residual_force=out[:, 3 + 7 * m],
        within_limits=within,
    )
    return result
