"""Exact statics with sagging cables (``statics="coupled"``), vectorised over poses.

Unknowns are the horizontal cable forces H_i. Each H_i fixes its catenary (PHYSICS.md), hence the
vertical force V_i - w L0_i the cable exerts on P. Equilibrium is linear in H horizontally,
sum H_i e_i = -W_xy, and nonlinear vertically, sum (V_i - w L0_i) = -W_z.

A rigid platform (:mod:`cdpr.platform`) adds the moments about its origin: with r_i = R b_i
the arm to cable i's end, sum r_i x (H_i e_i + (V_i - w L0_i) z) = -(R c) x W, three more
equations, linear in H_i and in the vertical forces, so the same linearisation holds them.

Sequential linearisation: about the current H, the vertical forces, the end-effector tensions and
the tension extremes along each cable are linearised in H_i, and the resulting bounded problem
(the same one the straight model solves, exactly in one dimension for 4 cables) gives the next H.
At a fixed point the linearisation is exact: equilibrium holds to rounding and the point is
optimal for the method's objective on the end-effector tensions.

For ``lp`` near a tie (the symmetry planes of a symmetric frame) the sum of tensions along the
one-dimensional solution curve is not linear: it can have an interior minimum, which the linear
steps jump across from end to end. Such poses are detected (a two-cycle) and their interior
minimum is found by a bracketed secant search (Illinois) on the slope of the sum along the curve.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cdpr import catenary
from cdpr.bounded import (
    BoundedProblem,
    closed_form,
    full_rank_rows,
    null_vector_3x4,
    slsqp,
    solve_bounded,
)
from cdpr.cancel import checkpoint
from cdpr.geometry import CableGeometry
from cdpr.options import METHODS, TensionMethod
from cdpr.robot import Robot
from cdpr.status import (
    STATUS_DTYPE,
    STATUS_INFEASIBLE,
    STATUS_INVALID,
    STATUS_NOT_CONVERGED,
    STATUS_OK,
)
from cdpr.tension import distribute_on
from cdpr.types import FloatArray

MAX_ITER = 40
# Convergence: every H_i changes by less than this, relatively.
RTOL = 1e-12
SEARCH_ITER = 60
CYCLE_AFTER = 6
# Steps of the second order (curved_step) converge linearly: they may take this many more.
CURVED_STEPS = 40
SLSQP_MAX_ITER = 100
SLSQP_ROUNDS = 4
# Beyond 8 cables every linearisation step is a QP per pose (HiGHS, SLSQP where it fails) and
# each SLSQP iteration costs about m^2: the steps and the fallback's rounds shrink with m, so a
# many-cable pose ends (`not_converged` at worst) in bounded time.
MANY_CABLES = 8


def max_steps(m: int) -> int:
    """Linearisation steps per pose: MAX_ITER up to 8 cables, 20 for 16, 10 from 32."""
    return MAX_ITER if m <= MANY_CABLES else max(10, MAX_ITER * MANY_CABLES // m)


def slsqp_rounds(m: int) -> int:
    return SLSQP_ROUNDS if m <= MANY_CABLES else 2


@dataclass(frozen=True)
class _Linearisation:
    V: FloatArray
    L0: FloatArray
    converged: np.ndarray  # (k,) all cables solved
    matrix: FloatArray  # (k, 3, m) linearised equilibrium ((k, 6, m) with the moments)
    rhs: FloatArray  # (k, 3) or (k, 6)
    lower: FloatArray  # (k, m) linearised tension limits as bounds on H
    upper: FloatArray
    tension: FloatArray  # (k, m) end-effector tensions
    slope: FloatArray  # (k, m) d tension / d H
    extremes: tuple[FloatArray, FloatArray, FloatArray, FloatArray]  # t_min, dt_min, t_max, dt_max


class _Coupled:
    def __init__(
        self,
        robot: Robot,
        geometry: CableGeometry,
        rows: np.ndarray,
        method: TensionMethod,
        *,
        relaxed: bool = False,
    ) -> None:
        self.relaxed = relaxed
        k = rows.size
        m = robot.n_cables
        self.robot = robot
        self.method = method
        self.d = geometry.horizontal_distance[rows]
        self.h = geometry.height[rows]
        self.w = np.broadcast_to(robot.weight_per_length, (k, m))
        self.inv_ea = np.broadcast_to(robot.inverse_stiffness, (k, m))
        self.e_xy = np.swapaxes(geometry.horizontal_unit[rows][..., :2], 1, 2)  # (k, 2, m)
        self.load = np.ascontiguousarray(geometry.load(robot)[rows])  # (k, 3) or (k, 6)
        arms = geometry.lever_arms
        if arms is None:
            self.arm_moments: tuple[FloatArray, FloatArray] | None = None
        else:
            # Moment per unit H (r_i x e_i) and per unit upward force (r_i x z), (k, 3, m).
            r = arms[rows]
            per_h = np.cross(r, geometry.horizontal_unit[rows])
            per_up = np.stack([r[..., 1], -r[..., 0], np.zeros_like(r[..., 0])], axis=-1)
            self.arm_moments = (np.swapaxes(per_h, 1, 2), np.swapaxes(per_up, 1, 2))
        self.low, self.high = (float(x) for x in robot.tension_limits)
        # Smallest horizontal force considered, per cable: below w d / 40 a cable would hang in a
        # loop some e^20 times longer than its span, which no tension limit admits.
        self.floor = np.maximum(1e-9 * (1.0 + self.high), self.w * self.d / 40.0)

    def state(self, idx: np.ndarray, H: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
        sloped = self.d[idx] > 0
        sol = catenary.solve_given_horizontal(
            np.where(H > 0, H, 1.0),
            np.where(sloped, self.d[idx], 1.0),
            self.h[idx],
            self.w[idx],
            self.inv_ea[idx],
        )
        converged = np.all(sol.converged & (H > 0) & sloped, axis=1)
        return sol.vertical_force, sol.cable_length, converged

    def linearise(self, idx: np.ndarray, H: FloatArray) -> _Linearisation:
        w = self.w[idx]
        floor = self.floor[idx]
        V, L0, converged = self.state(idx, H)
        dV, dL0 = catenary.horizontal_derivatives(H, V, L0, w, self.inv_ea[idx])
        Vb = V - w * L0
        dVb = dV - w * dL0
        t_eff = np.hypot(H, Vb)
        dt_eff = (H + Vb * dVb) / t_eff
        t_anc = np.hypot(H, V)
        dt_anc = (H + V * dV) / t_anc
        lowest_inside = (Vb < 0) & (V > 0)
        effector_smaller = t_eff < t_anc
        t_min = np.where(lowest_inside, H, np.where(effector_smaller, t_eff, t_anc))
        dt_min = np.where(lowest_inside, 1.0, np.where(effector_smaller, dt_eff, dt_anc))
        t_max = np.where(effector_smaller, t_anc, t_eff)
        dt_max = np.where(effector_smaller, dt_anc, dt_eff)
        with np.errstate(divide="ignore", invalid="ignore"):
            lower = np.where(dt_min > 0, H + (self.low - t_min) / dt_min, floor)
            upper = np.where(dt_max > 0, H + (self.high - t_max) / dt_max, np.inf)
        lower = np.maximum(np.where(np.isnan(lower), floor, lower), floor)
        upper = np.maximum(np.where(np.isnan(upper), np.inf, upper), lower)
        if self.relaxed:
            lower = floor.copy()
            upper = np.full_like(H, np.inf)
        load = self.load[idx]
        offset = Vb - dVb * H  # the vertical forces' part that does not move with H
        matrix = np.concatenate([self.e_xy[idx], dVb[:, None, :]], axis=1)
        rhs = -load.copy()
        rhs[:, 2] -= np.sum(offset, axis=1)
        if self.arm_moments is not None:
            per_h, per_up = self.arm_moments[0][idx], self.arm_moments[1][idx]
            matrix = np.concatenate([matrix, per_h + per_up * dVb[:, None, :]], axis=1)
            rhs[:, 3:] -= np.einsum("kjm,km->kj", per_up, offset)
        return _Linearisation(
            V,
            L0,
            converged,
            matrix,
            rhs,
            lower,
            upper,
            t_eff,
            dt_eff,
            (t_min, dt_min, t_max, dt_max),
        )

    def step(self, H: FloatArray, lin: _Linearisation) -> tuple[FloatArray, np.ndarray]:
        # The tensions linearised in H: t = (t(H) - slope H) + slope H'.
        linear_cost, quad_offset, quad_scale = self.method.costs(
            lin.tension - lin.slope * H, lin.slope, 0.5 * (self.low + self.high)
        )
        return _solve_step(lin, linear_cost, quad_offset, quad_scale, lin.converged)

    def curved_step(
        self, idx: np.ndarray, H: FloatArray, lin: _Linearisation
    ) -> tuple[FloatArray, np.ndarray]:
        """The ``lp`` step with the sum of tensions modelled to second order in H, for poses
        ``idx`` whose linear steps wander: sum t + t' dH + 1/2 t'' dH^2, t'' (diagonal, the
        objective is separable) by a difference of slopes, kept positive. Its fixed points
        are those of the linear step, and it can stop inside a face of the linearised set."""
        delta = 1e-6 * (1.0 + H)
        shifted = self.linearise(idx, H + delta)
        floor = 1e-6 * np.abs(lin.slope) / (1.0 + H)
        curvature = (shifted.slope - lin.slope) / delta
        curvature = np.where(np.isfinite(curvature) & (curvature > floor), curvature, floor)
        curvature = np.maximum(curvature, np.finfo(float).tiny)
        scale = np.sqrt(curvature)
        # 1/2 (a + b x)^2 = 1/2 t'' (x - H)^2 + t' (x - H) + const.
        offset = (lin.slope - curvature * H) / scale
        return _solve_step(lin, None, offset, scale, lin.converged & shifted.converged)


def _solve_step(
    lin: _Linearisation,
    linear_cost: FloatArray | None,
    quad_offset: FloatArray,
    quad_scale: FloatArray,
    valid: np.ndarray,
) -> tuple[FloatArray, np.ndarray]:
    """The bounded problem of a linearisation with the given objective."""
    problem = BoundedProblem(
        matrix=lin.matrix,
        rhs=lin.rhs,
        lower=lin.lower,
        upper=lin.upper,
        linear_cost=linear_cost,
        quad_offset=quad_offset,
        quad_scale=quad_scale,
    )
    return solve_bounded(problem, valid)


def _initial(
    robot: Robot, geometry: CableGeometry, rows: np.ndarray, method: TensionMethod
) -> tuple[FloatArray, np.ndarray]:
    """Horizontal forces of the straight model (where it is infeasible, of a relaxed closed
    form) and the straight model's status."""
    straight = distribute_on(robot, geometry, method)
    tau = straight.tensions[rows]
    missing = ~np.all(np.isfinite(tau), axis=1)
    if np.any(missing):
        low, high = (float(x) for x in robot.tension_limits)
        count = int(missing.sum())
        relaxed, _ = closed_form(
            geometry.structure_matrix[rows[missing]],
            -geometry.load(robot)[rows[missing]],
            np.full((count, robot.n_cables), 1e-3 * max(low, 1.0)),
            np.full((count, robot.n_cables), 1e3 * high),
            np.ones(count, dtype=bool),
        )
        tau[missing] = np.where(np.isfinite(relaxed), relaxed, 0.5 * (low + high))
    ratio = geometry.horizontal_distance[rows] / geometry.chord_length[rows]
    start = np.maximum(tau * ratio, 1e-6 * (1.0 + float(robot.tension_limits[1])))
    return start, straight.status[rows]


def coupled_horizontal_forces(
    robot: Robot,
    geometry: CableGeometry,
    rows: np.ndarray,
    method: TensionMethod,
    *,
    start: FloatArray | None = None,
    relaxed: bool = False,
    retry: bool = True,
) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """H, V, L0 (k, m) and status (k,) for the valid poses ``rows`` of ``geometry``.

    A pose whose linearised problem has no solution on the way (slack cables are far from
    linear in H) is retried once from an equilibrium found without the tension limits
    (``relaxed``: least norm, H > 0 only) before it is called infeasible.
    """
    problem = _Coupled(robot, geometry, rows, method, relaxed=relaxed)
    k, m = rows.size, robot.n_cables
    H, straight_status = _initial(robot, geometry, rows, method)
    H = np.maximum(H, problem.floor)
    singular = straight_status == STATUS_INVALID
    if start is not None:
        H = np.where(np.isfinite(start), start, H)
    H_start = H.copy()
    previous = np.full((k, m), np.nan)
    status = np.full(k, STATUS_NOT_CONVERGED, dtype=STATUS_DTYPE)
    # A singular structure matrix (rank < 3) is invalid for the sagging cables too.
    status[singular] = STATUS_INVALID
    active = ~singular
    cycling = np.zeros(k, dtype=bool)
    stuck = np.zeros(k, dtype=bool)
    end_a = np.full((k, m), np.nan)
    end_b = np.full((k, m), np.nan)
    curved = np.zeros(k, dtype=bool)
    for iteration in range(max_steps(m) + CURVED_STEPS):
        checkpoint()
        if iteration == max_steps(m):
            active &= curved
        a = np.flatnonzero(active)
        if a.size == 0:
            break
        Ha = H[a]
        lin = problem.linearise(a, Ha)
        # A linearisation with a non-finite entry is a numerical failure of that pose, not an
        # empty workspace: it leaves the linearised steps as not converged (SLSQP may solve it).
        broken = lin.converged & ~(
            np.all(np.isfinite(lin.matrix), axis=(1, 2)) & np.all(np.isfinite(lin.rhs), axis=1)
        )
        if np.any(broken):
            lin = replace(lin, converged=lin.converged & ~broken)
        H_new, sub_status = problem.step(Ha, lin)
        second = np.flatnonzero(curved[a])
        if second.size:
            H_new[second], sub_status[second] = problem.curved_step(
                a[second], Ha[second], _take(lin, second)
            )
        solved = sub_status == STATUS_OK
        step = np.where(solved[:, None], H_new - Ha, 0.0)
        # Damping: never shrink an H by more than 90 % in one step.
        with np.errstate(divide="ignore", invalid="ignore"):
            shrink = np.where(step < -0.9 * Ha, -0.9 * Ha / step, 1.0)
        H_next = Ha + np.min(shrink, axis=1, keepdims=True) * step
        small = solved & np.all(np.abs(step) <= RTOL * (1.0 + Ha), axis=1)
        # Still jumping after a few steps: an interior optimum of lp (see the module docstring).
        jumping = (
            solved & ~small & (iteration >= CYCLE_AFTER) & (lin.matrix.shape[1:] == (3, 4))
        ) & method.linear
        if np.any(jumping):
            # Bracket it by the two iterates farthest apart among the last three.
            j = np.flatnonzero(jumping)
            points = np.stack([previous[a[j]], Ha[j], H_next[j]], axis=1)  # (j, 3, m)
            pairs = ((0, 1), (1, 2), (0, 2))
            gaps = np.stack(
                [np.linalg.norm(points[:, p] - points[:, q], axis=1) for p, q in pairs], axis=1
            )
            best = np.argmax(np.nan_to_num(gaps, nan=-1.0), axis=1)
            first = np.array([pairs[b][0] for b in best])
            second = np.array([pairs[b][1] for b in best])
            rows_j = np.arange(j.size)
            end_a[a[j]] = points[rows_j, first]
            end_b[a[j]] = points[rows_j, second]
            cycling[a[j]] = True
        # Other shapes than 3 x 4 (more cables, a platform's moments) go on with steps of the
        # second order in the sum of tensions (_Coupled.curved_step).
        wandering = solved & ~small & (iteration >= CYCLE_AFTER) & method.linear & ~jumping
        curved[a[wandering]] = True
        # No step: the linearised limits admit no tensions, or a cable cannot hang at the
        # current H (it would have to be slack): the pose is outside the workspace.
        status[a[~solved]] = STATUS_INFEASIBLE
        stuck[a[~solved]] = True
        status[a[broken]] = STATUS_NOT_CONVERGED
        stuck[a[broken]] = False
        previous[a] = Ha
        H[a] = H_next
        status[a[small]] = STATUS_OK
        active[a[~solved | small | jumping]] = False
    if np.any(cycling):
        c = np.flatnonzero(cycling)
        H_c, ok_c = _interior_minimum(problem, c, end_a[c], end_b[c])
        H[c] = H_c
        status[c] = np.where(ok_c, STATUS_OK, STATUS_NOT_CONVERGED)
    if retry and not relaxed and np.any(stuck):
        again = np.flatnonzero(stuck)
        H_eq, _, _, status_eq = coupled_horizontal_forces(
            robot, geometry, rows[again], METHODS["min_norm"], relaxed=True, retry=False
        )
        balanced = status_eq == STATUS_OK
        if np.any(balanced):
            redo = again[balanced]
            H_re, _, _, status_re = coupled_horizontal_forces(
                robot, geometry, rows[redo], method, start=H_eq[balanced], retry=False
            )
            H[redo] = H_re
            status[redo] = status_re
    # What linearisation could not settle (strongly slack cables, more than four cables near a
    # tie) goes to SLSQP on the exact problem, one pose at a time: rare, and slower.
    # So do poses whose linearised steps found no solution even from the relaxed equilibrium,
    # where the straight model solves them or, for other than four cables (already solved pose
    # by pose), always. Four cables outside the straight workspace stay infeasible, which keeps
    # the vectorised path fast where a sample spends many candidates.
    unsettled = np.flatnonzero(
        ((status == STATUS_NOT_CONVERGED) & ~singular)
        | (stuck & (status == STATUS_INFEASIBLE) & ((straight_status == STATUS_OK) | (m != 4)))
    )
    if unsettled.size and not relaxed:
        H_s, ok_s = _slsqp(problem, unsettled, H_start[unsettled])
        H[unsettled] = np.where(ok_s[:, None], H_s, H[unsettled])
        status[unsettled[ok_s]] = STATUS_OK
    V = np.full((k, m), np.nan)
    L0 = np.full((k, m), np.nan)
    ok = np.flatnonzero(status == STATUS_OK)
    if ok.size:
        V_ok, L0_ok, converged = problem.state(ok, H[ok])
        V[ok], L0[ok] = V_ok, L0_ok
        t_min, t_max = catenary.tension_extremes(H[ok], V_ok, L0_ok, problem.w[ok])
        tol = 1e-7 * (1.0 + problem.high)
        within = np.all((t_min >= problem.low - tol) & (t_max <= problem.high + tol), axis=1)
        status[ok[~within]] = STATUS_INFEASIBLE
        status[ok[~converged]] = STATUS_NOT_CONVERGED
    return H, V, L0, status


def _take(lin: _Linearisation, rows: np.ndarray) -> _Linearisation:
    """The linearisation of the poses ``rows`` of ``lin``."""
    t_min, dt_min, t_max, dt_max = lin.extremes
    return _Linearisation(
        lin.V[rows],
        lin.L0[rows],
        lin.converged[rows],
        lin.matrix[rows],
        lin.rhs[rows],
        lin.lower[rows],
        lin.upper[rows],
        lin.tension[rows],
        lin.slope[rows],
        (t_min[rows], dt_min[rows], t_max[rows], dt_max[rows]),
    )


def _interior_minimum(
    problem: _Coupled, idx: np.ndarray, end_a: FloatArray, end_b: FloatArray
) -> tuple[FloatArray, np.ndarray]:
    """Minimum of the sum of end-effector tensions along the solution curve between two ends."""
    direction = end_b - end_a
    span = np.linalg.norm(direction, axis=1)
    direction = direction / span[:, None]

    def on_curve(t: FloatArray, H: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """The equilibrium point with direction . (H - end_a) = t, and the sum's slope there."""
        ok = np.ones(idx.size, dtype=bool)
        singular = np.zeros(idx.size, dtype=bool)
        for _ in range(30):
            lin = problem.linearise(idx, H)
            system = np.concatenate([lin.matrix, direction[:, None, :]], axis=1)
            rhs = np.concatenate(
                [lin.rhs, (t + np.einsum("nj,nj->n", direction, end_a))[:, None]], axis=1
            )
            H_new, solvable = _solve_rows(system, rhs)
            # A singular system (a slack cable, no curve through the point) fails that pose
            # only: it keeps its H and goes to the fallback.
            singular |= ~solvable
            H_new = np.where(singular[:, None], H, H_new)
            moved = np.where(singular, 0.0, np.max(np.abs(H_new - H) / (1.0 + np.abs(H)), axis=1))
            H = H_new
            ok = lin.converged & np.all(H > 0, axis=1) & ~singular
            if np.all(moved <= RTOL):
                break
        lin = problem.linearise(idx, H)
        null, _ = null_vector_3x4(lin.matrix)
        slope = np.einsum("nj,nj->n", lin.slope, null) / np.einsum("nj,nj->n", direction, null)
        return H, slope, ok & lin.converged & ~singular

    t_lo = np.zeros(idx.size)
    t_hi = span.copy()
    H_lo, s_lo, ok_lo = on_curve(t_lo, end_a.copy())
    H_hi, s_hi, ok_hi = on_curve(t_hi, end_b.copy())
    bracketed = ok_lo & ok_hi & (s_lo < 0) & (s_hi > 0)
    H = np.where((s_lo < 0)[:, None], H_hi, H_lo)  # unbracketed: the end the slope points to
    side = np.zeros(idx.size, dtype=int)
    settled = np.zeros(idx.size, dtype=bool)
    for _ in range(SEARCH_ITER):
        checkpoint()
        t = np.where(bracketed, t_hi - s_hi * (t_hi - t_lo) / (s_hi - s_lo), t_lo)
        H_t, s_t, ok_t = on_curve(t, np.where(bracketed[:, None], 0.5 * (H_lo + H_hi), H_lo))
        H = np.where(bracketed[:, None], H_t, H)
        go_hi = s_t > 0
        # Illinois: halve the slope kept at the end that did not move twice in a row.
        s_lo = np.where(go_hi & (side == 1), 0.5 * s_lo, s_lo)
        s_hi = np.where(~go_hi & (side == -1), 0.5 * s_hi, s_hi)
        t_hi = np.where(go_hi, t, t_hi)
        s_hi = np.where(go_hi, s_t, s_hi)
        t_lo = np.where(go_hi, t_lo, t)
        s_lo = np.where(go_hi, s_lo, s_t)
        side = np.where(go_hi, 1, -1)
        bracketed &= ok_t
        settled = bracketed & ((t_hi - t_lo <= 1e-12 * (1.0 + span)) | (s_t == 0))
        if np.all(~bracketed | settled):
            break
    # Only a bracketed, settled search found the minimum; the others go to the fallback.
    ok = settled & np.all(np.isfinite(H), axis=1) & np.all(H > 0, axis=1)
    return H, ok


def _solve_rows(system: FloatArray, rhs: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """x (k, n) with system x = rhs for a (k, n, n) stack, and which rows could be solved:
    a singular or non-finite row gives NaN and False instead of raising for the whole stack."""
    eye = np.eye(system.shape[-1])
    usable = np.all(np.isfinite(system), axis=(1, 2)) & np.all(np.isfinite(rhs), axis=1)
    usable &= full_rank_rows(np.where(usable[:, None, None], system, eye))
    safe = np.where(usable[:, None, None], system, eye)
    x = np.linalg.solve(safe, np.where(usable[:, None], rhs, 0.0)[..., None])[..., 0]
    return np.where(usable[:, None], x, np.nan), usable


def _slsqp(problem: _Coupled, idx: np.ndarray, start: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Per pose: SLSQP on the exact coupled problem, then Newton steps onto exact equilibrium."""
    H_out = np.full_like(start, np.nan)
    ok = np.zeros(idx.size, dtype=bool)
    middle = 0.5 * (problem.low + problem.high)
    tolerance = 1e-9 * (1.0 + float(np.max(np.linalg.norm(problem.load[idx], axis=1))))
    for j, p in enumerate(idx):
        checkpoint()
        row = np.array([p])
        cache: dict[bytes, _Linearisation] = {}
        floor = problem.floor[p]

        def lin(
            H: FloatArray,
            row: np.ndarray = row,
            floor: FloatArray = floor,
            cache: dict[bytes, _Linearisation] = cache,
        ) -> _Linearisation:
            key = H.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = problem.linearise(row, np.maximum(H, floor)[None, :])
            return cache[key]

        def objective(H: FloatArray) -> float:
            state = lin(H)
            return problem.method.objective(state.tension[0], state.slope[0], middle)[0]

        def gradient(H: FloatArray) -> FloatArray:
            state = lin(H)
            return problem.method.objective(state.tension[0], state.slope[0], middle)[1]

        def equilibrium(H: FloatArray) -> FloatArray:
            state = lin(H)
            return state.matrix[0] @ H - state.rhs[0]

        def limits(H: FloatArray) -> FloatArray:
            t_min, _, t_max, _ = lin(H).extremes
            return np.concatenate([t_min[0] - problem.low, problem.high - t_max[0]])

        def limits_jacobian(H: FloatArray) -> FloatArray:
            _, dt_min, _, dt_max = lin(H).extremes
            return np.concatenate([np.diag(dt_min[0]), -np.diag(dt_max[0])])

        # Start taut: a horizontal force below the weight of a span of cable means a deep loop,
        # where the problem is far from linear and SLSQP loses its way.
        taut = problem.w[p] * problem.d[p]
        x0 = np.maximum(np.nan_to_num(start[j], nan=middle), np.maximum(problem.floor[p], taut))
        result = None
        previous = np.inf
        stalled = False
        # Rounds of SLSQP_MAX_ITER iterations, continued while SLSQP is still making progress
        # (iteration limit, status 9) from a point that already balances the load.
        for _ in range(slsqp_rounds(problem.robot.n_cables)):
            try:
                result = slsqp(
                    objective,
                    gradient,
                    x0,
                    bounds=[(float(f), None) for f in problem.floor[p]],
                    equality=(equilibrium, lambda H: lin(H).matrix[0]),
                    inequality=(limits, limits_jacobian),
                    ftol=1e-13,
                    maxiter=SLSQP_MAX_ITER,
                )
            except (ValueError, np.linalg.LinAlgError):
                result = None
                break
            x0 = np.asarray(result.x, dtype=np.float64)
            close = np.max(np.abs(equilibrium(x0))) <= 1e3 * tolerance
            if result.status != 9 or not close:
                break
            if abs(float(result.fun) - previous) <= 1e-12 * (1.0 + abs(float(result.fun))):
                stalled = True  # a whole round at the iteration limit without progress
                break
            previous = float(result.fun)
        if result is None:
            continue
        H = np.asarray(result.x, dtype=np.float64)
        for _ in range(8):  # onto exact equilibrium, by least-norm Newton corrections
            state = lin(H)
            if not state.converged[0]:
                break
            residual = state.matrix[0] @ H - state.rhs[0]
            if np.max(np.abs(residual)) <= 0.1 * tolerance:
                break
            if not (np.all(np.isfinite(state.matrix[0])) and np.all(np.isfinite(residual))):
                break
            try:
                H = H - np.linalg.lstsq(state.matrix[0], residual, rcond=None)[0]
            except np.linalg.LinAlgError:
                break
        state = lin(H)
        balanced = state.converged[0] and np.max(np.abs(state.matrix[0] @ H - state.rhs[0])) <= (
            tolerance
        )
        # Status 8 (no descent along the search direction), or a round at the iteration limit
        # whose objective did not move, is how SLSQP often ends at the optimum of these flat
        # problems; the point is accepted only balanced and within limits.
        t_min, _, t_max, _ = lin(H).extremes
        within = np.all(t_min[0] >= problem.low - 1e-7 * (1.0 + problem.high)) and np.all(
            t_max[0] <= problem.high * (1.0 + 1e-9) + 1e-7
        )
        finished = result.status in (0, 8) or (result.status == 9 and stalled)
        if finished and balanced and within and np.all(H > 0):
            H_out[j] = H
            ok[j] = True
    return H_out, ok
