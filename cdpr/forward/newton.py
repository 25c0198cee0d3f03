"""Newton on the whole square system of sagging cables: P and every cable's (H_i, V_i), 3 + 2m
equations. Each cable's 2 x 2 block depends on P only, so it is eliminated and every step solves
a 3 x 3 Schur system: the cost is linear in m."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr import catenary
from cdpr.cancel import checkpoint
from cdpr.forward.chords import Cables, Chords, chords
from cdpr.forward.rows import rows_all, rows_max, rows_min, rows_sum
from cdpr.linalg import Symmetric3, solve_symmetric3
from cdpr.robot import Robot
from cdpr.types import FloatArray

NEWTON_MAX_ITER = 60
# Converged: every catenary closes to this fraction of (1 + chord) and the force on P is below
# this fraction of (1 + |W| + the sum of the tensions); then one more (polishing) step.
CLOSURE_RTOL = 1e-13
FORCE_RTOL = 1e-13
# A Newton step never moves P by more than this fraction of its shortest cable chord.
MAX_MOVE = 0.25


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
