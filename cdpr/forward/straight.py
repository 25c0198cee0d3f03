"""Straight cables: the least-squares pose of |A_i - P| = L0_i, the start of the sagging solve
and the answer of the inextensible straight model."""

from __future__ import annotations

import numpy as np

from cdpr.forward.chords import chords
from cdpr.forward.rows import rows_all, rows_sum
from cdpr.linalg import solve_symmetric3
from cdpr.robot import Robot
from cdpr.types import FloatArray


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
            active, c, residual = active[~worse], c.take(~worse), residual[~worse]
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
