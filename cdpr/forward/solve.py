"""Forward kinematics with sagging cables: where the end effector settles for given lengths.

Given the unstrained lengths L0_i the winches paid out, find the end-effector position P and each
cable's horizontal force H_i and anchor vertical force V_i such that every cable, an Irvine
catenary of length L0_i (inextensible or elastic, per-cable properties), closes from its anchor to
P (two equations per cable) and the cable forces balance the load on P (three equations): 3 + 2m
equations in 3 + 2m unknowns, the same equilibrium as ``statics="coupled"`` (docs/physics.md).

Method (docs/physics.md has the derivation): Newton on the whole system from the straight-cable
least-squares pose (or ``initial_poses``), each cable's 2 x 2 block eliminated so that a step is a
3 x 3 solve; what that does not settle goes to a globalised Newton on P alone, with a line search
on the effector's potential energy, which is convex: the equilibrium is unique where it exists.
Lengths whose inextensible cables reach no common point have none: status ``unreachable``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cdpr import catenary
from cdpr.cancel import checkpoint
from cdpr.compiled import switch as compiled
from cdpr.forward.chords import Cables, Chords, chords, least_norm_tensions
from cdpr.forward.globalised import descend, settle
from cdpr.forward.newton import NewtonResult, catenary_newton
from cdpr.forward.result import FKResult, as_cable_lengths
from cdpr.forward.rows import rows_all, rows_any, rows_sum
from cdpr.forward.start import first_order_start
from cdpr.forward.straight import straight_pose
from cdpr.forward.tolerances import (
    ABSURD_LENGTH,
    CHUNK_POSES,
    CLOSURE_TOLERANCE,
    FORCE_TOLERANCE,
    LIMITS_RTOL,
    START_RTOL,
)
from cdpr.geometry import check_choice
from cdpr.options import CABLE_MODELS, DEFAULT_CABLE_MODEL
from cdpr.robot import Robot
from cdpr.status import STATUS_DTYPE, STATUS_INVALID, STATUS_NOT_CONVERGED, STATUS_OK
from cdpr.types import FloatArray


def _as_starts(initial_poses: ArrayLike | None, n: int) -> FloatArray | None:
    if initial_poses is None:
        return None
    try:
        array = np.asarray(initial_poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            "`initial_poses` must be an array of numbers of shape (3,) or (n, 3)"
        ) from None
    if array.shape == (3,):
        array = np.broadcast_to(array, (n, 3))
    if array.shape != (n, 3):
        raise ValueError(
            f"`initial_poses` must have shape (3,) or ({n}, 3), one per row of "
            f"`cable_lengths`, got {array.shape}"
        )
    return array


def forward_kinematics(
    robot: Robot,
    cable_lengths: ArrayLike,
    *,
    cable_model: str = DEFAULT_CABLE_MODEL,
    initial_poses: ArrayLike | None = None,
) -> FKResult:
    """Where the end effector settles, and the cable forces, for given unstrained lengths.

    Parameters
    ----------
    robot : Robot
    cable_lengths : (m,) or (n, m) array, m
        Unstrained lengths L0 (what the winches paid out).
    cable_model : {"catenary", "straight"}
        ``catenary``: the exact equilibrium of sagging cables (the coupled statics).
        ``straight``: weightless straight cables; inextensible ones give the least-squares pose
        (over-determined for m > 3) and the least-norm tensions that hold it, elastic ones the
        exact equilibrium with Hooke's stretch.
    initial_poses : (3,) or (n, 3) array, m, optional
        Where each solve starts (a warm start along a path); a non-finite row, or none given,
        starts from the straight-cable least-squares pose.

    Returns
    -------
    FKResult
    """
    if robot.platform is not None:  # 6-number poses: cdpr.platform.forward
        from cdpr.platform import forward as platform

        if not robot.platform.is_point:
            return platform.platform_forward_kinematics(
                robot, cable_lengths, cable_model=cable_model, initial_poses=initial_poses
            )
        # Every attachment at the origin: the point mass, its free orientation reported as zero.
        check_choice("cable_model", cable_model, CABLE_MODELS)
        lengths = as_cable_lengths(robot, cable_lengths)
        starts6 = platform.as_starts(initial_poses, lengths.shape[0])
        point = forward_kinematics(
            robot.with_changes(platform=None),
            lengths,
            cable_model=cable_model,
            initial_poses=None if starts6 is None else starts6[:, :3],
        )
        return platform.with_zero_orientation(point)
    check_choice("cable_model", cable_model, CABLE_MODELS)
    lengths = as_cable_lengths(robot, cable_lengths)
    starts = _as_starts(initial_poses, lengths.shape[0])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        if lengths.shape[0] <= CHUNK_POSES:
            return _forward(robot, lengths, starts, cable_model)
        return FKResult.concatenate(
            [
                _forward(
                    robot,
                    lengths[s : s + CHUNK_POSES],
                    None if starts is None else starts[s : s + CHUNK_POSES],
                    cable_model,
                )
                for s in range(0, lengths.shape[0], CHUNK_POSES)
            ]
        )


@dataclass
class _Solution:
    """Per-row unknowns of the valid rows, filled in by a model."""

    P: FloatArray
    H: FloatArray
    V: FloatArray
    status: np.ndarray
    # catenary: Newton's last evaluation of the system (closure residuals, force)
    newton: NewtonResult | None = None
    # straight models: their own misfit, and the (signed: least norm may push) cable tensions
    length_residual: FloatArray | None = None
    tension: FloatArray | None = None


def _forward(
    robot: Robot, lengths: FloatArray, starts: FloatArray | None, cable_model: str
) -> FKResult:
    checkpoint()  # a caller's deadline or cancellation (cdpr.cancel), once per chunk
    n, m = lengths.shape
    valid = rows_all(np.isfinite(lengths) & (lengths > 0))
    rows = np.flatnonzero(valid)
    status = np.full(n, STATUS_INVALID, dtype=STATUS_DTYPE)
    L0 = lengths[rows]
    start = None if starts is None else starts[rows]
    if compiled.enabled():
        from cdpr.compiled import forward as compiled_forward

        weightless = compiled_forward.parameters(robot).weightless
    else:
        weightless = not np.any(robot.weight_per_length > 0)
    if weightless:
        cable_model = "straight"  # weightless cables hang straight, as in inverse_kinematics
    if rows.size == 0:
        nothing = np.empty((0, m))
        solution = _Solution(
            np.empty((0, 3)),
            nothing,
            nothing,
            np.empty(0, dtype=STATUS_DTYPE),
            length_residual=nothing,
            tension=nothing,
        )
    elif cable_model == "catenary":
        solution = _catenary(robot, L0, start)
    elif np.all(robot.inverse_stiffness > 0):
        solution = _straight_elastic(robot, L0, start)
    else:
        solution = _straight_rigid(robot, L0, start)
    status[rows] = solution.status
    return _assemble(robot, lengths, rows, status, solution)


def _straight_tensions(robot: Robot, P: FloatArray) -> FloatArray:
    """Least-norm tensions (k, m) of straight cables that hold P: U^T (U U^T)^-1 (-W)."""
    return least_norm_tensions(robot.wrench, chords(robot.anchors, P))[0]


def _start(robot: Robot, L0: FloatArray, start: FloatArray | None) -> FloatArray:
    """The straight-cable least-squares pose (to START_RTOL: a start), or the given start where
    it is finite."""
    if start is None:
        return straight_pose(robot, L0, rtol=START_RTOL)[0]
    given = rows_all(np.isfinite(start))
    if np.all(given):
        return np.array(start, dtype=np.float64)
    P = np.array(start, dtype=np.float64)
    missing = np.flatnonzero(~given)
    P[missing] = straight_pose(robot, L0[missing], rtol=START_RTOL)[0]
    return P


def _catenary(robot: Robot, L0: FloatArray, start: FloatArray | None) -> _Solution:
    k, m = L0.shape

    def every_cable() -> Cables:
        return Cables(
            L0,
            np.broadcast_to(robot.weight_per_length, (k, m)),
            np.broadcast_to(robot.inverse_stiffness, (k, m)),
        )

    cables: Cables | None = None
    reference_start: FloatArray | None = None
    if compiled.enabled():
        from cdpr.compiled import forward as compiled_forward

        P0, result = compiled_forward.start_and_newton(robot, L0, start)
        # Absurd lengths (a catenary of next to no tension can be 1e50 m long) leave the
        # start and Newton at the mercy of the last bits: the reference solves those rows.
        limit = ABSURD_LENGTH * (1.0 + np.abs(robot.anchors).max())
        absurd = np.flatnonzero(rows_any(L0 > limit))
        if absurd.size:
            cables = every_cable()
            sub = cables.take(absurd)
            # the reference's starts of the whole block: their rounding depends on its shape
            reference_start = _start(robot, L0, start)
            P0[absurd] = reference_start[absurd]
            P1, H0, V0 = first_order_start(robot, sub, P0[absurd])
            again = catenary_newton(robot, sub, P1, H0, V0)
            for f in fields(NewtonResult):
                getattr(result, f.name)[absurd] = getattr(again, f.name)
    else:
        cables = every_cable()
        P0 = _start(robot, L0, start)
        P1, H0, V0 = first_order_start(robot, cables, P0)
        result = catenary_newton(robot, cables, P1, H0, V0)
    status = np.where(result.converged, STATUS_OK, STATUS_NOT_CONVERGED).astype(STATUS_DTYPE)
    failed = np.flatnonzero(~result.converged)
    if failed.size:
        if compiled.enabled():
            # The globalised solver starts from the reference's own straight poses of the
            # block (they differ from the compiled ones in the last bits, which absurd lengths
            # amplify).
            cables = every_cable()
            if reference_start is None:
                reference_start = _start(robot, L0, start)
            P0[failed] = reference_start[failed]
        assert cables is not None
        status[failed], found = settle(robot, cables.take(failed), P0[failed])
        if found is not None:
            again, rows = found
            for f in fields(NewtonResult):
                getattr(result, f.name)[failed[rows]] = getattr(again, f.name)
    return _Solution(result.P, result.H, result.V, status, newton=result)


def _straight_rigid(robot: Robot, L0: FloatArray, start: FloatArray | None) -> _Solution:
    """Inextensible straight cables: the least-squares pose and the least-norm tensions."""
    P, converged = straight_pose(robot, L0, start=start)
    tau = _straight_tensions(robot, P)
    c = chords(robot.anchors, P)
    return _straight_solution(P, converged, c, tau, length_residual=c.chord - L0)


def _straight_elastic(robot: Robot, L0: FloatArray, start: FloatArray | None) -> _Solution:
    """Elastic straight cables: tension EA (chord / L0 - 1) where taut, 0 where slack."""
    anchors = robot.anchors
    stiffness = 1.0 / robot.inverse_stiffness  # EA, (m,)

    def tensions(idx: np.ndarray, points: FloatArray) -> tuple[Any, FloatArray, FloatArray]:
        c = chords(anchors, points)
        return c, np.maximum(stiffness * (c.chord / L0[idx] - 1.0), 0.0), stiffness / L0[idx]

    def force(
        idx: np.ndarray, points: FloatArray
    ) -> tuple[FloatArray, tuple[FloatArray, ...], np.ndarray]:
        c, tau, axial = tensions(idx, points)
        u = (c.dx / c.chord, c.dy / c.chord, c.dz / c.chord)
        total = np.stack([np.sum(tau * ui, axis=1) for ui in u], axis=1) + robot.wrench
        taut = tau > 0
        along = np.where(taut, axial, 0.0) - tau / c.chord
        across = tau / c.chord

        def entry(i: int, j: int) -> FloatArray:
            return np.sum(along * u[i] * u[j] + (across if i == j else 0.0), axis=1)

        K = (entry(0, 0), entry(0, 1), entry(0, 2), entry(1, 1), entry(1, 2), entry(2, 2))
        return total, K, np.all(c.chord > 0, axis=1)

    P0 = _start(robot, L0, start)
    size = 1.0 + float(np.max(np.abs(anchors)))
    P, converged = descend(force, P0, step_tol=np.full(P0.shape[0], 1e-14 * size))
    c, tau, _ = tensions(np.arange(P.shape[0]), P)
    stretched = L0 * (1.0 + tau * robot.inverse_stiffness)
    return _straight_solution(P, converged, c, tau, length_residual=c.chord - stretched)


def _straight_solution(
    P: FloatArray, converged: np.ndarray, c: Chords, tau: FloatArray, *, length_residual: FloatArray
) -> _Solution:
    """A straight model's solution: tensions tau along the chords c, and its own misfit."""
    status = np.where(converged, STATUS_OK, STATUS_NOT_CONVERGED).astype(STATUS_DTYPE)
    return _Solution(
        P,
        tau * c.d / c.chord,
        tau * c.dz / c.chord,
        status,
        length_residual=length_residual,
        tension=tau,
    )


def _assemble(
    robot: Robot, lengths: FloatArray, rows: np.ndarray, status: np.ndarray, solution: _Solution
) -> FKResult:
    if solution.newton is not None and compiled.enabled():
        from cdpr.compiled import forward as compiled_forward

        return compiled_forward.assemble_result(
            robot, lengths, rows, status, solution.P, solution.H, solution.V, solution.newton
        )
    n, m = lengths.shape
    out = {
        name: np.full((n, m), np.nan)
        for name in (
            "chord_length",
            "sag_length",
            "length_residual",
            "horizontal_tension",
            "vertical_force",
            "tension_anchor",
            "tension_effector",
        )
    }
    poses = np.full((n, 3), np.nan)
    residual_force = np.full(n, np.nan)
    within = np.zeros(n, dtype=bool)
    L0 = lengths[rows]
    P, H, V = solution.P, solution.H, solution.V
    w = robot.weight_per_length
    c = chords(robot.anchors, P)
    local = status[rows].copy()
    if solution.newton is not None:  # catenary: how far each cable's end misses P
        newton = solution.newton
        spanned = np.hypot(c.d + newton.span_residual, c.dz + newton.rise_residual)
        length_residual = c.chord - spanned
        effector = newton.effector_force
        residual = np.sqrt(rows_sum(newton.force * newton.force))
        # Converged rows must also meet the contract, to what rounding of P allows.
        attainable = (
            FORCE_TOLERANCE * (1.0 + np.linalg.norm(robot.wrench)) + 2.0 * newton.force_floor
        )
        balanced = (residual <= attainable) & rows_all(
            np.abs(length_residual) <= CLOSURE_TOLERANCE * (1.0 + c.chord)
        )
        local[(local == STATUS_OK) & ~balanced] = STATUS_NOT_CONVERGED
        status[rows] = local
    else:
        assert solution.length_residual is not None  # a straight model's own misfit
        length_residual = solution.length_residual
        effector = V
        force = (
            np.stack(
                [np.sum(H * c.ex, axis=1), np.sum(H * c.ey, axis=1), np.sum(effector, axis=1)],
                axis=1,
            )
            + robot.wrench
        )
        residual = np.sqrt(np.sum(force * force, axis=1))
    ok = local == STATUS_OK
    keep = rows[ok]
    low, high = (float(x) for x in robot.tension_limits)
    if solution.tension is None:
        t_min, t_max = catenary.tension_extremes(H[ok], V[ok], L0[ok], w)
        tension_anchor = np.hypot(H[ok], V[ok])
        tension_effector = np.hypot(H[ok], effector[ok])
    else:  # a straight cable's tension is the same along it
        t_min = t_max = tension_anchor = tension_effector = solution.tension[ok]
    tol = LIMITS_RTOL * (1.0 + high)
    within[keep] = rows_all((t_min >= low - tol) & (t_max <= high + tol))
    poses[keep] = P[ok]
    out["chord_length"][keep] = c.chord[ok]
    out["sag_length"][keep] = L0[ok] - c.chord[ok]
    out["length_residual"][keep] = length_residual[ok]
    out["horizontal_tension"][keep] = H[ok]
    out["vertical_force"][keep] = V[ok]
    out["tension_anchor"][keep] = tension_anchor
    out["tension_effector"][keep] = tension_effector
    residual_force[keep] = residual[ok]
    return FKResult(
        poses=poses,
        status=status,
        cable_length=lengths,
        residual_force=residual_force,
        within_limits=within,
        **out,
    )
