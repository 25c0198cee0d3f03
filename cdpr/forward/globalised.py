"""The globalised solver of forward kinematics, for what Newton from its start cannot settle.

:func:`settle` takes rows of sagging cables through three stages: :func:`reach` finds a point
every inextensible cable reaches (or proves there is none: ``unreachable``), :func:`descend`
minimises the effector's potential energy from there, which is convex (docs/physics.md), and
:func:`cdpr.forward.newton.catenary_newton` finishes from where it ends. :func:`descend` also
solves elastic straight cables. Few rows get here, and each costs far more than Newton's
(docs/benchmarks.md); vectorised over the rows all the same.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdpr import catenary
from cdpr.cancel import checkpoint
from cdpr.forward.chords import Cables, Chords, chords
from cdpr.forward.newton import NewtonResult, catenary_newton, linearise
from cdpr.forward.rows import rows_all, rows_any, rows_max, rows_min, rows_sum
from cdpr.linalg import positive_definite3, solve_symmetric3
from cdpr.robot import Robot
from cdpr.status import STATUS_DTYPE, STATUS_NOT_CONVERGED, STATUS_OK, STATUS_UNREACHABLE
from cdpr.types import FloatArray

DESCENT_MAX_ITER = 200
LINE_SEARCH_HALVINGS = 40
# The descent hands over to Newton once its steps are this small (relative to the robot's size),
# and starts at least this far (relative to L0) inside every inextensible cable's reach.
HANDOVER_RTOL = 1e-8
REACH_MARGIN = 1e-4


def settle(
    robot: Robot, cables: Cables, P0: FloatArray
) -> tuple[np.ndarray, tuple[NewtonResult, np.ndarray] | None]:
    """Rows of sagging cables from the poses P0 (k, 3): the status of each (k,) (``ok`` where
    Newton converged, ``unreachable``, or ``not_converged``), and Newton's result for the rows
    that reached it, with their indices."""
    status, found = _settle(robot, cables, P0)
    if found is not None:
        result, rows = found
        status[rows[result.converged]] = STATUS_OK
    return status, found


def _settle(
    robot: Robot, cables: Cables, P0: FloatArray
) -> tuple[np.ndarray, tuple[NewtonResult, np.ndarray] | None]:
    k = cables.L0.shape[0]
    status = np.full(k, STATUS_NOT_CONVERGED, dtype=STATUS_DTYPE)
    rigid = robot.inverse_stiffness == 0
    P = P0.copy()
    inside = np.ones(k, dtype=bool)
    if np.any(rigid):
        P, verdict = reach(
            robot, cables.L0, rigid, P0, REACH_MARGIN * np.mean(cables.L0[:, rigid], axis=1)
        )
        status[verdict == OUTSIDE] = STATUS_UNREACHABLE
        inside = verdict == INSIDE
    rows = np.flatnonzero(inside)
    if rows.size == 0:
        return status, None
    sub = cables.take(rows)
    anchors = robot.anchors

    def force(
        idx: np.ndarray, points: FloatArray
    ) -> tuple[FloatArray, tuple[FloatArray, ...], np.ndarray]:
        part = sub.take(idx)
        c = chords(anchors, points)
        sol = catenary.solve_given_length(part.L0, c.d, c.dz, part.w, part.inv_ea)
        ok = rows_all(sol.converged)
        lin = linearise(
            robot,
            part,
            points,
            np.where(ok[:, None], sol.horizontal_tension, 1.0),
            np.where(ok[:, None], sol.vertical_force, 0.0),
        )
        return lin.force, lin.stiffness, ok

    def project(idx: np.ndarray, start: FloatArray, trial: FloatArray) -> FloatArray:
        return into_reach(anchors[rigid], sub.L0[idx][:, rigid], start, trial)

    size = 1.0 + float(np.max(np.abs(anchors)))
    P_d, _ = descend(
        force,
        P[rows],
        step_tol=np.full(rows.size, HANDOVER_RTOL * size),
        project=project if np.any(rigid) else None,
    )
    c = chords(anchors, P_d)
    sol = catenary.solve_given_length(sub.L0, c.d, c.dz, sub.w, sub.inv_ea)
    return status, (
        catenary_newton(robot, sub, P_d, sol.horizontal_tension, sol.vertical_force),
        rows,
    )


# ----------------------------------------------------------------------------------------------
# Newton on P with a line search on the energy
# ----------------------------------------------------------------------------------------------
ForceFunction = Callable[
    [np.ndarray, FloatArray], tuple[FloatArray, tuple[FloatArray, ...], np.ndarray]
]


Projection = Callable[[np.ndarray, FloatArray, FloatArray], FloatArray]


def descend(
    force: ForceFunction,
    P: FloatArray,
    *,
    step_tol: FloatArray,
    project: Projection | None = None,
    max_iter: int = DESCENT_MAX_ITER,
) -> tuple[FloatArray, np.ndarray]:
    """Minimise the convex potential energy E(P) of k effectors, given only its gradient.

    ``force(rows, P)`` returns the net force F = -grad E (k', 3) on the effectors ``rows`` at
    P (k', 3), the stiffness K = -dF/dP (six entries) and whether P is inside the lengths'
    reach. Each step is Newton's, K d = F (the gradient direction where K is not positive
    definite), and is halved until the new point Q is inside and F(Q) . (Q - P) >= 0: then
    E(P) >= E(Q) + F(Q) . (Q - P) >= E(Q) by convexity, whatever the path to Q. That lets
    ``project(rows, P, Q)`` bend a step back into the reach (a taut cable turns the effector
    about its anchor, which a straight step cannot follow). Stops when a full Newton step is
    below ``step_tol`` (k,) m. Returns P and converged (k,).
    """
    P = P.copy()
    k = P.shape[0]
    converged = np.zeros(k, dtype=bool)
    active = np.arange(k)
    F, K, inside = force(active, P)
    if not np.all(inside):
        active = active[inside]
        F, K = F[inside], tuple(s[inside] for s in K)
    for _ in range(max_iter):
        checkpoint()
        if active.size == 0:
            break
        step, _ = solve_symmetric3(K, F)
        descent = positive_definite3(K) & rows_all(np.isfinite(step)) & (rows_sum(step * F) > 0)
        trace = K[0] + K[3] + K[5]
        gradient_step = F / np.where(trace > 0, trace, 1.0)[:, None]
        step = np.where(descent[:, None], step, gradient_step)
        alpha = np.ones(active.size)
        pending = np.arange(active.size)
        P_new = P[active].copy()
        F_new = np.full_like(F, np.nan)
        K_new = tuple(np.full_like(s, np.nan) for s in K)
        for _ in range(LINE_SEARCH_HALVINGS):
            start = P[active[pending]]
            trial = start + alpha[pending, None] * step[pending]
            if project is not None:
                trial = project(active[pending], start, trial)
            F_t, K_t, inside_t = force(active[pending], trial)
            moved = trial - start
            accept = inside_t & (rows_sum(F_t * moved) >= 0) & rows_any(moved != 0)
            accepted = pending[accept]
            P_new[accepted] = trial[accept]
            F_new[accepted] = F_t[accept]
            for target, source in zip(K_new, K_t, strict=True):
                target[accepted] = source[accept]
            alpha[pending[~accept]] *= 0.5
            pending = pending[~accept]
            if pending.size == 0:
                break
        ok = np.ones(active.size, dtype=bool)
        ok[pending] = False  # no acceptable step at all: stuck
        P[active[ok]] = P_new[ok]
        newton_size = np.sqrt(rows_sum(step * step))
        # Converged: a full Newton step below the tolerance (a damped one says nothing) ...
        small = ok & descent & (newton_size <= step_tol[active])
        # ... or one so small that rounding hides the energy's slope along it.
        small |= ~ok & descent & (newton_size <= 1e3 * step_tol[active])
        converged[active[small]] = True
        keep = ok & ~small
        active = active[keep]
        F = F_new[keep]
        K = tuple(s[keep] for s in K_new)
    return P, converged


def into_reach(
    anchors: FloatArray, L0: FloatArray, start: FloatArray, trial: FloatArray, rounds: int = 4
) -> FloatArray:
    """``trial`` (k, 3) moved radially toward each anchor (m', 3) whose cable (L0 (k, m'))
    it overstretches, so that each cable keeps at least half the slack it had at ``start``:
    a few rounds of sequential projections onto the shrunk balls (convex)."""
    slack = L0 - chords(anchors, start).chord
    radius = L0 - 0.5 * np.maximum(slack, 0.0)
    Q = trial.copy()
    for _ in range(rounds):
        moved = False
        for i in range(anchors.shape[0]):
            offset = Q - anchors[i]
            distance = np.sqrt(rows_sum(offset * offset))
            over = distance > radius[:, i]
            if np.any(over):
                moved = True
                scale = np.where(over, radius[:, i] / np.where(over, distance, 1.0), 1.0)
                Q = anchors[i] + offset * scale[:, None]
        if not moved:
            break
    return Q


# ----------------------------------------------------------------------------------------------
# Reach of inextensible cables
# ----------------------------------------------------------------------------------------------
REACH_SHARPNESS = (1e-3, 1e-5, 1e-7, 1e-9, 1e-11)  # 1 / beta, relative to the robot's size
REACH_MAX_ITER = 60
INSIDE, UNDECIDED, OUTSIDE = 1, 0, -1


def reach(
    robot: Robot, L0: FloatArray, cables: np.ndarray, P: FloatArray, margin: FloatArray
) -> tuple[FloatArray, np.ndarray]:
    """A point inside every ball |A_i - P| < L0_i of the cables ``cables`` (m,) bool, near P.

    The balls' intersection is convex, and empty exactly when min_P max_i g_i(P) > 0 with the
    excesses g_i = |A_i - P| - L0_i. Newton on their smooth maximum Psi (log-sum-exp with
    sharpness beta, max g <= Psi <= max g + log(m) / beta) from P, stopped at the first point
    whose excesses are all below -margin (k,): that point is inside. Psi is convex, so at any
    point P, Psi(Q) >= Psi(P) + grad . (Q - P) over the ball of cable i, which holds the whole
    intersection: if that lower bound, less log(m) / beta, is positive, no point is reached by
    every cable. Where neither is decided the sharpness grows. Returns P and INSIDE / OUTSIDE /
    UNDECIDED per row.
    """
    anchors = robot.anchors[cables]
    lengths = L0[:, cables]
    count = int(cables.sum())
    size = 1.0 + float(np.max(np.abs(robot.anchors)))
    P = P.copy()
    verdict = np.full(P.shape[0], UNDECIDED)
    for sharpness in REACH_SHARPNESS:
        beta = 1.0 / (sharpness * size)
        active = np.flatnonzero(verdict == UNDECIDED)
        for _ in range(REACH_MAX_ITER):
            if active.size == 0:
                break
            Pa, La = P[active], lengths[active]
            c = chords(anchors, Pa)
            excess = c.chord - La
            worst = rows_max(excess)
            psi, gradient, hessian = _smooth_max(c, excess, beta)
            slope = np.sqrt(rows_sum(gradient * gradient))
            to_anchor = anchors[None, :, :] - Pa[:, None, :]  # (k, m', 3)
            bound = (
                psi
                + rows_min(np.einsum("kmi,ki->km", to_anchor, gradient) - slope[:, None] * La)
                - np.log(count) / beta
            )
            inside = worst < -margin[active]
            outside = ~inside & (bound > 0)
            settled = ~inside & ~outside & (slope * rows_min(La) <= 1e-3 / beta)
            verdict[active[inside | (settled & (worst < 0))]] = INSIDE
            verdict[active[outside]] = OUTSIDE
            moving = ~inside & ~outside & ~settled
            step, _ = solve_symmetric3(hessian, -gradient)
            newton = (
                positive_definite3(hessian)
                & rows_all(np.isfinite(step))
                & (rows_sum(step * gradient) < 0)
            )
            # Elsewhere (far from every ball Psi is almost linear): the step that would bring
            # the linear model of Psi to -2 margin.
            target = psi + 2.0 * margin[active]
            polyak = -gradient * (target / np.maximum(slope, 1e-300) ** 2)[:, None]
            step = np.where(newton[:, None], step, polyak)
            length = np.sqrt(rows_sum(step * step))
            step *= np.minimum(1.0, size / np.maximum(length, 1e-300))[:, None]
            decrease = -rows_sum(step * gradient)
            alpha = np.ones(active.size)
            worse = moving.copy()
            for _ in range(40):  # Armijo on Psi
                trial = chords(anchors, Pa + alpha[:, None] * step)
                psi_t = _smooth_max(trial, trial.chord - La, beta, value_only=True)[0]
                worse = moving & ~(psi_t <= psi - 0.25 * alpha * decrease)
                if not np.any(worse):
                    break
                alpha = np.where(worse, 0.5 * alpha, alpha)
            moved = moving & ~worse  # a row with no descent left is as settled as it gets
            P[active[moved]] = Pa[moved] + alpha[moved, None] * step[moved]
            active = active[moved]
    return P, verdict


def _smooth_max(
    c: Chords, excess: FloatArray, beta: float, *, value_only: bool = False
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, ...]]:
    """Psi = log(sum exp(beta g)) / beta, its gradient (k, 3) and Hessian (six entries)."""
    top = np.max(excess, axis=1, keepdims=True)
    weights = np.exp(beta * (excess - top))
    total = np.sum(weights, axis=1, keepdims=True)
    psi = top[:, 0] + np.log(total[:, 0]) / beta
    if value_only:
        return psi, excess, ()
    p = weights / total
    ux, uy, uz = c.dx / c.chord, c.dy / c.chord, c.dz / c.chord
    mean = np.stack([rows_sum(p * ux), rows_sum(p * uy), rows_sum(p * uz)], axis=1)
    gradient = -mean
    curvature = p / c.chord

    def entry(a: FloatArray, b: FloatArray, i: int, j: int, same: bool) -> FloatArray:
        geometric = np.sum(curvature * ((1.0 if same else 0.0) - a * b), axis=1)
        spread = beta * (rows_sum(p * a * b) - mean[:, i] * mean[:, j])
        return geometric + spread

    hessian = (
        entry(ux, ux, 0, 0, True),
        entry(ux, uy, 0, 1, False),
        entry(ux, uz, 0, 2, False),
        entry(uy, uy, 1, 1, True),
        entry(uy, uz, 1, 2, False),
        entry(uz, uz, 2, 2, True),
    )
    return psi, gradient, hessian
