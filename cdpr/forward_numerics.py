"""Numerics of forward kinematics (:mod:`cdpr.forward`), vectorised over poses.

Three solvers share the same pieces (a cable's flexibility, the effector's 3 x 3 stiffness, a
symmetric 3 x 3 solve):

- :func:`straight_pose` — Gauss-Newton on |A_i - P| = L0_i: the straight-cable least-squares
  pose, the start of the sagging solve.
- :func:`first_order_start` — the equilibrium linearised about that pose: tensions compatible
  with the lengths, and the pose they put the effector at.
- :func:`catenary_newton` — Newton on the whole square system (P and every cable's (H_i, V_i),
  3 + 2m equations). Each cable's 2 x 2 block depends on P only, so it is eliminated and every
  step solves a 3 x 3 Schur system: the cost is linear in m.

What Newton does not settle goes to :mod:`cdpr.forward_globalised`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cdpr import catenary
from cdpr.cancel import checkpoint
from cdpr.robot import Robot
from cdpr.types import FloatArray

NEWTON_MAX_ITER = 60
# Converged: every catenary closes to this fraction of (1 + chord) and the force on P is below
# this fraction of (1 + |W| + the sum of the tensions); then one more (polishing) step.
CLOSURE_RTOL = 1e-13
FORCE_RTOL = 1e-13
# A Newton step never moves P by more than this fraction of its shortest cable chord.
MAX_MOVE = 0.25


# Below this many rows numpy's own reductions are quicker (one call instead of m - 1).
FEW_ROWS = 64


def rows_sum(x: FloatArray) -> FloatArray:
    """Sum over the last axis of a (k, m) array, column by column: numpy's reduction over a short
    last axis is 10-30x slower than m - 1 additions of strided columns (measured: 345 us
    against 25 us for 16,384 x 4)."""
    if x.shape[0] < FEW_ROWS:
        return x.sum(axis=1)
    total = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        total += x[:, j]
    return total


def rows_max(x: FloatArray) -> FloatArray:
    """Maximum over the last axis of a (k, m) array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return x.max(axis=1)
    return functools.reduce(np.maximum, (x[:, j] for j in range(x.shape[1])))


def rows_min(x: FloatArray) -> FloatArray:
    """Minimum over the last axis of a (k, m) array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return x.min(axis=1)
    return functools.reduce(np.minimum, (x[:, j] for j in range(x.shape[1])))


def rows_all(x: np.ndarray) -> np.ndarray:
    """All over the last axis of a (k, m) bool array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return np.asarray(x.all(axis=1))
    return functools.reduce(np.logical_and, (x[:, j] for j in range(x.shape[1])))


def rows_any(x: np.ndarray) -> np.ndarray:
    """Any over the last axis of a (k, m) bool array (see :func:`rows_sum`)."""
    if x.shape[0] < FEW_ROWS:
        return np.asarray(x.any(axis=1))
    return functools.reduce(np.logical_or, (x[:, j] for j in range(x.shape[1])))


@dataclass(frozen=True)
class Cables:
    """Per-cable constants of a batch: lengths and properties, all (k, m)."""

    L0: FloatArray
    w: FloatArray
    inv_ea: FloatArray

    def take(self, rows: np.ndarray) -> Cables:
        return Cables(self.L0[rows], self.w[rows], self.inv_ea[rows])


@dataclass(frozen=True)
class Chords:
    """Straight geometry from P (k, 3) to every anchor: components, spans, unit vectors (k, m)."""

    dx: FloatArray
    dy: FloatArray
    dz: FloatArray
    chord: FloatArray
    d: FloatArray
    ex: FloatArray  # horizontal unit vector toward the anchor
    ey: FloatArray


def chords(anchors: FloatArray, P: FloatArray) -> Chords:
    dx = anchors[:, 0] - P[:, 0:1]
    dy = anchors[:, 1] - P[:, 1:2]
    dz = anchors[:, 2] - P[:, 2:3]
    d = np.sqrt(dx * dx + dy * dy)
    safe = np.where(d > 0, d, np.inf)
    return Chords(dx, dy, dz, np.sqrt(d * d + dz * dz), d, dx / safe, dy / safe)


Symmetric3 = Sequence[FloatArray]  # the six entries s00, s01, s02, s11, s12, s22, each (k,)


def solve_symmetric3(s: Symmetric3, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """x (k, 3) with S x = r for symmetric 3 x 3 matrices S given by their six entries, by the
    adjugate; and det S (k,). Where det S is 0 the solution is NaN."""
    s00, s01, s02, s11, s12, s22 = s
    a00 = s11 * s22 - s12 * s12
    a01 = s02 * s12 - s01 * s22
    a02 = s01 * s12 - s02 * s11
    a11 = s00 * s22 - s02 * s02
    a12 = s01 * s02 - s00 * s12
    a22 = s00 * s11 - s01 * s01
    det = s00 * a00 + s01 * a01 + s02 * a02
    inv = 1.0 / np.where(det != 0, det, np.nan)
    x = np.empty_like(r)
    x[:, 0] = (a00 * r[:, 0] + a01 * r[:, 1] + a02 * r[:, 2]) * inv
    x[:, 1] = (a01 * r[:, 0] + a11 * r[:, 1] + a12 * r[:, 2]) * inv
    x[:, 2] = (a02 * r[:, 0] + a12 * r[:, 1] + a22 * r[:, 2]) * inv
    return x, det


def positive_definite3(s: Symmetric3) -> np.ndarray:
    """Sylvester's criterion: all leading principal minors > 0."""
    s00, s01, s02, s11, s12, s22 = s
    minor2 = s00 * s11 - s01 * s01
    det = (
        s00 * (s11 * s22 - s12 * s12)
        - s01 * (s01 * s22 - s12 * s02)
        + s02 * (s01 * s12 - s11 * s02)
    )
    return (s00 > 0) & (minor2 > 0) & (det > 0)


def least_norm_tensions(
    wrench: FloatArray, c: Chords
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, ...]]:
    """Least-norm straight-cable tensions (k, m) with U tau = -W, U = [u_1 ... u_m], by the
    3 x 3 normal equations; and the unit vectors u (k, 3, m) and U U^T (six entries)."""
    u = np.stack([c.dx / c.chord, c.dy / c.chord, c.dz / c.chord], axis=1)
    gram = tuple(np.einsum("kj,kj->k", u[:, i], u[:, j]) for i, j in _UPPER)
    y, _ = solve_symmetric3(gram, np.broadcast_to(-wrench, (u.shape[0], 3)).copy())
    return np.einsum("kij,ki->kj", u, y), u, gram


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


# ----------------------------------------------------------------------------------------------
# Straight cables: the least-squares pose
# ----------------------------------------------------------------------------------------------
def trilateration(robot: Robot, L0: FloatArray) -> FloatArray:
    """A first pose (k, 3) from |A_i - P|^2 = L0_i^2, linear after subtracting the mean equation.

    When the anchors are (nearly) coplanar the linear equations fix P in their plane only; the
    mean sphere then gives two mirror points and the one on the side of the load W is taken (the
    effector hangs from its cables).
    """
    anchors = robot.anchors
    centre = anchors.mean(axis=0)
    spread = anchors - centre
    norms2 = rows_sum(anchors * anchors)
    rhs = 0.5 * (norms2 - norms2.mean() - L0 * L0 + np.mean(L0 * L0, axis=1, keepdims=True))
    u, sigma, vt = np.linalg.svd(spread, full_matrices=False)
    if sigma[2] > 0.25 * sigma[0]:
        return rhs @ np.linalg.pinv(spread).T
    in_plane = rhs @ ((vt[:2].T / sigma[:2]) @ u[:, :2].T).T  # least norm, in the plane
    normal = vt[2]
    offset = in_plane - centre
    along = offset @ normal
    radius2 = np.mean(L0 * L0, axis=1) - np.mean(rows_sum(spread * spread))
    depth = np.sqrt(np.maximum(radius2 - (rows_sum(offset * offset) - along * along), 0.0))
    side = 1.0 if float(robot.wrench @ normal) >= 0.0 else -1.0
    return in_plane + (side * depth - along)[:, None] * normal


def straight_pose(
    robot: Robot,
    L0: FloatArray,
    start: FloatArray | None = None,
    *,
    rtol: float = 1e-13,
    max_iter: int = 60,
) -> tuple[FloatArray, np.ndarray]:
    """Least-squares pose (k, 3) of |A_i - P| = L0_i by Gauss-Newton, and (k,) converged (the
    last step below ``rtol`` of the robot's size). Finite rows of ``start`` replace the
    trilateration start. A step that raises the sum of squares is halved instead."""
    P = trilateration(robot, L0)
    if start is not None:
        given = rows_all(np.isfinite(start))
        P[given] = start[given]
    anchors = robot.anchors
    tolerance = rtol * (1.0 + float(np.max(np.abs(anchors))))
    k = P.shape[0]
    done = np.zeros(k, dtype=bool)
    cost = np.full(k, np.inf)
    step = np.zeros((k, 3))
    for _ in range(max_iter):
        active = np.flatnonzero(~done)
        if active.size == 0:
            break
        c = chords(anchors, P[active])
        residual = c.chord - L0[active]
        new_cost = rows_sum(residual * residual)
        worse = new_cost > cost[active] * (1.0 + 1e-12) + 1e-300
        if np.any(worse):  # back half-way along the last step, and look again
            back = active[worse]
            step[back] *= 0.5
            P[back] -= step[back]
            done[back] = np.sqrt(rows_sum(step[back] ** 2)) <= tolerance
            active, c, residual = active[~worse], _take_chords(c, ~worse), residual[~worse]
            new_cost = new_cost[~worse]
        cost[active] = new_cost
        ux, uy, uz = c.dx / c.chord, c.dy / c.chord, c.dz / c.chord
        gradient = np.stack(
            [rows_sum(ux * residual), rows_sum(uy * residual), rows_sum(uz * residual)], axis=1
        )
        move, _ = solve_symmetric3(
            (
                rows_sum(ux * ux),
                rows_sum(ux * uy),
                rows_sum(ux * uz),
                rows_sum(uy * uy),
                rows_sum(uy * uz),
                rows_sum(uz * uz),
            ),
            gradient,
        )
        move = np.where(np.isfinite(move), move, 0.0)
        step[active] = move
        P[active] += move
        done[active] = np.sqrt(rows_sum(move * move)) <= tolerance
    return P, done


def _take_chords(c: Chords, rows: np.ndarray) -> Chords:
    return Chords(
        c.dx[rows], c.dy[rows], c.dz[rows], c.chord[rows], c.d[rows], c.ex[rows], c.ey[rows]
    )


# ----------------------------------------------------------------------------------------------
# Sagging cables
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Linearised:
    """The system at (P, H, V) and its Schur complement on P.

    ``stiffness`` (six (k,) entries of the symmetric 3 x 3 matrix K = -dF/dP with every cable
    kept on its catenary) is the effector's stiffness: positive definite at an equilibrium.
    """

    chords: Chords
    span_residual: FloatArray  # (k, m) m
    rise_residual: FloatArray
    force: FloatArray  # (k, 3) N, net force on P
    flex_inverse: tuple[FloatArray, FloatArray, FloatArray]  # d(H, V)/d(d, h): hh, hv, vv
    stiffness: tuple[FloatArray, ...]
    effector_force: FloatArray  # (k, m) V - w L0


def linearise(
    robot: Robot, cables: Cables, P: FloatArray, H: FloatArray, V: FloatArray
) -> Linearised:
    c = chords(robot.anchors, P)
    closure = catenary.closure_given_length(H, V, cables.L0, c.d, c.dz, cables.w, cables.inv_ea)
    inv_det = 1.0 / (closure.span_by_h * closure.rise_by_v - closure.span_by_v**2)
    k_hh = closure.rise_by_v * inv_det
    k_hv = -closure.span_by_v * inv_det
    k_vv = closure.span_by_h * inv_det
    force = np.empty((P.shape[0], 3))
    force[:, 0] = rows_sum(H * c.ex)
    force[:, 1] = rows_sum(H * c.ey)
    force[:, 2] = rows_sum(closure.effector_force)
    force += robot.wrench
    # K = sum_i B_i^T J_i^-1 B_i + (H_i / d_i)(I - e_i e_i^T) on the horizontal block, where
    # B_i = [e_i; z] maps a move of P to the change of (d_i, h_i) (with a minus sign).
    geometric = H / np.where(c.d > 0, c.d, np.inf)
    radial = k_hh - geometric
    exy = c.ex * c.ey
    stiffness = (
        rows_sum(geometric + radial * c.ex * c.ex),
        rows_sum(radial * exy),
        rows_sum(k_hv * c.ex),
        rows_sum(geometric + radial * c.ey * c.ey),
        rows_sum(k_hv * c.ey),
        rows_sum(k_vv),
    )
    return Linearised(
        c,
        closure.span_residual,
        closure.rise_residual,
        force,
        (k_hh, k_hv, k_vv),
        stiffness,
        closure.effector_force,
    )


def force_floor(stiffness: Symmetric3, P: FloatArray, anchors: FloatArray) -> FloatArray:
    """The smallest net force (k,) N that can be resolved at P: a stiffness K (six entries)
    times the rounding of a position. A short taut cable is so stiff (1e13 N/m for 17 cm of
    the paper's rope at 1.7 kN) that moving P by one ulp changes its pull by 0.01 N."""
    s00, s01, s02, s11, s12, s22 = (np.abs(x) for x in stiffness)
    norm = np.maximum(np.maximum(s00 + s01 + s02, s01 + s11 + s12), s02 + s12 + s22)
    size = 1.0 + rows_max(np.abs(P)) + float(np.abs(anchors).max())
    return 8.0 * np.finfo(float).eps * size * norm


@dataclass(frozen=True)
class NewtonResult:
    """What :func:`catenary_newton` ends with: the unknowns, and for converged rows the
    evaluation of the system at them (NaN elsewhere), which the result reports."""

    P: FloatArray  # (k, 3)
    H: FloatArray  # (k, m)
    V: FloatArray
    converged: np.ndarray  # (k,)
    iterations: np.ndarray  # (k,)
    span_residual: FloatArray  # (k, m)
    rise_residual: FloatArray
    effector_force: FloatArray
    force: FloatArray  # (k, 3)
    force_floor: FloatArray  # (k,)


def catenary_newton(
    robot: Robot,
    cables: Cables,
    P: FloatArray,
    H: FloatArray,
    V: FloatArray,
    max_iter: int = NEWTON_MAX_ITER,
) -> NewtonResult:
    """Newton on the 3 + 2m equations from (P, H, V). Steps are shortened to keep every H
    positive (and below ten times itself) and to move P by at most MAX_MOVE of its shortest
    chord; rows that blow up stop, not converged. Converged: every cable closes and the force
    is at rounding level (relative, or :func:`force_floor`), then one more step, whose result
    is evaluated once more for the answer."""
    P, H, V = P.copy(), H.copy(), V.copy()
    k, m = H.shape
    converged = np.zeros(k, dtype=bool)
    iterations = np.zeros(k, dtype=int)
    final = {
        name: np.full((k, m), np.nan)
        for name in ("span_residual", "rise_residual", "effector_force")
    }
    final_force = np.full((k, 3), np.nan)
    final_floor = np.full(k, np.nan)
    load = 1.0 + float(np.linalg.norm(robot.wrench))
    # The working set: rows still iterating, compacted when a quarter of it has finished.
    rows = np.arange(k)
    work = cables
    Pw, Hw, Vw = P, H, V
    polishing = np.zeros(k, dtype=bool)
    running = np.ones(k, dtype=bool)
    for _ in range(max_iter + 1):
        checkpoint()
        if not running.any():
            break
        if running.sum() < 0.75 * running.size:
            keep = np.flatnonzero(running)
            P[rows], H[rows], V[rows] = Pw, Hw, Vw
            rows, work = rows[keep], work.take(keep)
            Pw, Hw, Vw = P[rows], H[rows], V[rows]
            polishing, running = polishing[keep], running[keep]
        lin = linearise(robot, work, Pw, Hw, Vw)
        closure = np.maximum(np.abs(lin.span_residual), np.abs(lin.rise_residual))
        closes = rows_all(closure <= CLOSURE_RTOL * (1.0 + lin.chords.chord))
        force = rows_max(np.abs(lin.force))
        close = closes & (force <= FORCE_RTOL * (load + rows_sum(np.sqrt(Hw * Hw + Vw * Vw))))
        # Converged rows take one more (polishing) step; this is its evaluation: they stop.
        finished = running & polishing
        floor = None
        if np.any(finished | (closes & ~close)):  # the floor only matters there
            floor = force_floor(lin.stiffness, Pw, robot.anchors)
            close |= closes & (force <= floor)
        if np.any(finished):
            assert floor is not None
            done = rows[finished]
            converged[done] = True
            final["span_residual"][done] = lin.span_residual[finished]
            final["rise_residual"][done] = lin.rise_residual[finished]
            final["effector_force"][done] = lin.effector_force[finished]
            final_force[done] = lin.force[finished]
            final_floor[done] = floor[finished]
        blown = ~(rows_all(np.isfinite(lin.force)) & rows_all(Hw > 0))
        polishing |= close
        stop = finished | blown
        step_p, step_h, step_v = _newton_step(lin)
        with np.errstate(divide="ignore", invalid="ignore"):
            # Never shrink an H by more than 90 % in one step, nor grow it more than tenfold.
            shrink = rows_min(
                np.where(
                    step_h < -0.9 * Hw,
                    -0.9 * Hw / step_h,
                    np.where(step_h > 9.0 * Hw, 9.0 * Hw / step_h, 1.0),
                )
            )
            move = np.sqrt(rows_sum(step_p * step_p))
            limit = MAX_MOVE * rows_min(lin.chords.chord)
            ratio = np.minimum(shrink, np.where(move > limit, limit / move, 1.0))
        good = (
            np.isfinite(ratio)
            & rows_all(np.isfinite(step_h))
            & rows_all(np.isfinite(step_v))
            & rows_all(np.isfinite(step_p))
        )
        stop |= ~good
        go = running & ~stop
        iterations[rows[go]] += 1
        if go.all():
            ratio = ratio[:, None]
            Pw, Hw, Vw = Pw + ratio * step_p, Hw + ratio * step_h, Vw + ratio * step_v
        else:
            ratio = np.where(go, ratio, 0.0)[:, None]
            Pw = Pw + ratio * np.where(go[:, None], step_p, 0.0)
            Hw = Hw + ratio * np.where(go[:, None], step_h, 0.0)
            Vw = Vw + ratio * np.where(go[:, None], step_v, 0.0)
        running &= ~stop
    P[rows], H[rows], V[rows] = Pw, Hw, Vw
    return NewtonResult(
        P, H, V, converged, iterations, force=final_force, force_floor=final_floor, **final
    )


def _newton_step(lin: Linearised) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The Newton step (dP (k, 3), dH, dV (k, m)) from the Schur system on P."""
    c = lin.chords
    k_hh, k_hv, k_vv = lin.flex_inverse
    g1, g2 = lin.span_residual, lin.rise_residual
    a = k_hh * g1 + k_hv * g2
    b = k_hv * g1 + k_vv * g2
    # K dP = F - sum_i B_i^T J_i^-1 g_i
    rhs = lin.force.copy()
    rhs[:, 0] -= rows_sum(c.ex * a)
    rhs[:, 1] -= rows_sum(c.ey * a)
    rhs[:, 2] -= rows_sum(b)
    step_p, _ = solve_symmetric3(lin.stiffness, rhs)
    r1 = g1 + c.ex * step_p[:, 0:1] + c.ey * step_p[:, 1:2]
    r2 = g2 + step_p[:, 2:3]
    return step_p, -(k_hh * r1 + k_hv * r2), -(k_hv * r1 + k_vv * r2)


# ----------------------------------------------------------------------------------------------
# The start of the sagging solve
# ----------------------------------------------------------------------------------------------
BRACKET_NODES = 8
BRACKET_REFINEMENTS = 8


def _sag(tau: FloatArray, c: Chords, cables: Cables) -> FloatArray:
    """Sag length L0(tau) - chord (k, ..., m) of cables held by straight-cable tensions tau at
    the chords c: the inextensible closed form, shortened by the mean stretch."""
    expand = (slice(None),) + (None,) * (tau.ndim - 2) + (slice(None),)
    d, h, chord = c.d[expand], c.dz[expand], c.chord[expand]
    H = np.maximum(tau, 1e-300) * d / chord
    _, length = catenary.inextensible_given_horizontal(
        H, np.where(d > 0, d, 1e-300), h, cables.w[expand]
    )
    return length / (1.0 + tau * cables.inv_ea[expand]) - chord


def first_order_start(
    robot: Robot, cables: Cables, P: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(P, H, V) for the first Newton step, from the equilibrium linearised about P (k, 3).

    With straight-cable tensions tau (U tau = -W) and the sag sigma_i(tau_i) that tension gives
    each cable, the lengths are L0 = c(P + dP) + sigma with c(P + dP) ~ c(P) - U^T dP, so
    U^T dP = r + sigma(tau), r = c(P) - L0: solvable when r + sigma is orthogonal to the null
    space of U. For four cables, tau = tau_p + lambda n, and n . (r + sigma(tau_p + lambda n))
    falls strictly from +inf to -inf over the lambdas that keep every tension positive: its root,
    with the sag of a shallow cable for sigma, is bracketed on a grid and refined by regula falsi
    (Illinois). For other cable counts the least-norm tensions (unique for three cables) are
    taken, kept positive. dP then uses the catenary's sag for those tensions.
    """
    m = cables.L0.shape[1]
    c = chords(robot.anchors, P)
    tau, u, gram = least_norm_tensions(robot.wrench, c)
    residual = c.chord - cables.L0
    floor = 0.1 * (np.linalg.norm(robot.wrench) + rows_sum(cables.w * cables.L0)) / m
    if m == 4:
        tau = _compatible_tensions(u, tau, residual, c, cables)
    tau = np.where(np.isfinite(tau), np.maximum(tau, floor[:, None]), floor[:, None])
    move, _ = solve_symmetric3(gram, np.einsum("kij,kj->ki", u, residual + _sag(tau, c, cables)))
    length = np.sqrt(rows_sum(move * move))
    limit = MAX_MOVE * rows_min(c.chord)
    move *= np.where(np.isfinite(length), np.minimum(1.0, limit / np.maximum(length, 1e-300)), 0.0)[
        :, None
    ]
    P = P + move
    c = chords(robot.anchors, P)
    H = tau * c.d / c.chord
    # V from the (inextensible) catenary with that H through P: a cable's closure is most
    # sensitive to its direction (turning a taut cable about its anchor moves its end by L0 per
    # radian); its stretch hardly turns it.
    V, _ = catenary.inextensible_given_horizontal(H, np.where(c.d > 0, c.d, 1.0), c.dz, cables.w)
    V = np.where(np.isfinite(V), V, tau * c.dz / c.chord + cables.w * cables.L0)
    return P, H, V


def _null_vector4(u: FloatArray) -> FloatArray:
    """Unit null vectors (k, 4) of (k, 3, 4) matrices, by cofactors (3 x 3 determinants)."""
    x, y, z = u[:, 0], u[:, 1], u[:, 2]  # (k, 4) rows

    def minor(i: int, j: int, q: int) -> FloatArray:
        return (
            x[:, i] * (y[:, j] * z[:, q] - y[:, q] * z[:, j])
            - x[:, j] * (y[:, i] * z[:, q] - y[:, q] * z[:, i])
            + x[:, q] * (y[:, i] * z[:, j] - y[:, j] * z[:, i])
        )

    null = np.stack([minor(1, 2, 3), -minor(0, 2, 3), minor(0, 1, 3), -minor(0, 1, 2)], axis=1)
    return null / np.sqrt(rows_sum(null * null))[:, None]


def _compatible_tensions(
    u: FloatArray, tau_p: FloatArray, residual: FloatArray, c: Chords, cables: Cables
) -> FloatArray:
    """Four cables: the tensions tau_p + lambda n whose sags the lengths can take (see
    :func:`first_order_start`); tau_p where no lambda keeps every tension positive."""
    n = _null_vector4(u)
    with np.errstate(divide="ignore", invalid="ignore"):
        to_zero = -tau_p / n
    low = rows_max(np.where(n > 0, to_zero, -np.inf))
    high = rows_min(np.where(n < 0, to_zero, np.inf))
    usable = np.isfinite(low) & np.isfinite(high) & (low < high)
    if not np.any(usable):
        return tau_p
    rows = np.flatnonzero(usable)
    tp, nr, rr = tau_p[rows], n[rows], residual[rows]
    lo, width = low[rows], (high - low)[rows]
    # The sag of a shallow cable (the parabola): sigma = w^2 d^2 c / (24 tau^2) - c tau / EA.
    # It only places the root: the step dP below takes the catenary's own sag.
    chord = c.chord[rows]
    bending = (cables.w[rows] * c.d[rows]) ** 2 * chord / 24.0
    stretch = chord * cables.inv_ea[rows]

    def gap(lam: FloatArray) -> FloatArray:  # lam (k, J) -> n . (r + sigma) (k, J)
        tau = tp[:, None, :] + lam[..., None] * nr[:, None, :]
        sag = bending[:, None, :] / (tau * tau) - stretch[:, None, :] * tau
        return np.einsum("kjm,km->kj", sag + rr[:, None, :], nr)

    # Chebyshev nodes: dense near the ends, where one cable goes slack and sigma grows as 1/tau^2
    t = 0.5 * (1.0 - np.cos(np.pi * (np.arange(BRACKET_NODES) + 0.5) / BRACKET_NODES))
    lam = lo[:, None] + width[:, None] * t
    values = gap(lam)
    falls = (values[:, :-1] > 0) & (values[:, 1:] <= 0)
    found = rows_any(falls)
    j = np.argmax(falls, axis=1)
    r = np.arange(rows.size)
    a, b = lam[r, j], lam[r, j + 1]
    fa, fb = values[r, j], values[r, j + 1]
    side = np.zeros(rows.size)
    for _ in range(BRACKET_REFINEMENTS):
        x = b - fb * (b - a) / (fb - fa)
        fx = gap(x[:, None])[:, 0]
        right = fx <= 0  # the root is left of x: x replaces b
        fa = np.where(right & (side == 1), 0.5 * fa, fa)
        fb = np.where(~right & (side == -1), 0.5 * fb, fb)
        a, fa = np.where(right, a, x), np.where(right, fa, fx)
        b, fb = np.where(right, x, b), np.where(right, fx, fb)
        side = np.where(right, 1, -1)
    root = np.where(fb == fa, 0.5 * (a + b), b - fb * (b - a) / (fb - fa))
    tau = tau_p.copy()
    chosen = tp + root[:, None] * nr
    ok = found & np.isfinite(root) & rows_all(chosen > 0)
    tau[rows[ok]] = chosen[ok]
    return tau
