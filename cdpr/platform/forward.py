"""Forward kinematics of a rigid platform: where it settles, and how it turns, for given lengths.

Given the unstrained lengths L0_i, find the pose (origin p, orientation R) and every cable's
(H_i, V_i) such that each catenary of length L0_i closes from its anchor A_i to B_i = p + R b_i
and the cable forces balance the platform's weight in force and moment: 6 + 2m equations in
6 + 2m unknowns, the equilibrium of ``statics="coupled"`` (docs/physics.md, "Rigid platforms").

Method (:mod:`cdpr.platform.forward_newton`): the straight-cable least-squares pose (Gauss-Newton
on the chords), the equilibrium linearised about it (tensions compatible with the lengths, and
the pose step their sag asks for), then Newton on the whole system with every cable's 2 x 2 block
eliminated (a 6 x 6 solve per step). Rows Newton does not settle are tried again from the
straight pose linearised about repeatedly, with steps a fifth as long. Inextensible cables that
cannot all span their chords at any pose (two anchors further apart than their cables and the
platform between them reach, or a one-sided least squares of the chords over their lengths that
stays positive) are ``unreachable``. Poses are returned as [x, y, z, roll, pitch, yaw], angles
in (-pi, pi].

:func:`cdpr.forward.forward_kinematics` calls :func:`platform_forward_kinematics` for robots with
a ``platform``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from cdpr import catenary
from cdpr.cancel import checkpoint
from cdpr.forward.chords import Cables
from cdpr.forward.newton import NEWTON_MAX_ITER
from cdpr.forward.result import FKResult, as_cable_lengths
from cdpr.forward.tolerances import (
    CHUNK_POSES,
    CLOSURE_TOLERANCE,
    FORCE_TOLERANCE,
    LIMITS_RTOL,
    START_RTOL,
)
from cdpr.geometry import check_choice
from cdpr.options import CABLE_MODELS, DEFAULT_CABLE_MODEL
from cdpr.platform.forward_newton import (
    Frame,
    catenary_newton,
    first_order_start,
    frame,
    limit_ratio,
    load,
    pose_system,
    solve6,
    straight_pose,
    turn,
)
from cdpr.platform.pose import rotation_matrices, wrap_angles
from cdpr.robot import Robot
from cdpr.status import (
    STATUS_DTYPE,
    STATUS_INVALID,
    STATUS_NOT_CONVERGED,
    STATUS_OK,
    STATUS_UNREACHABLE,
)
from cdpr.types import FloatArray

__all__ = [
    "PLATFORM_FK_FIELDS",
    "PlatformFKResult",
    "as_starts",
    "platform_forward_kinematics",
    "with_zero_orientation",
]

# Newton's second try starts from the straight pose linearised about RETRY_PASSES times (each
# pass from where the last one put the platform) and moves a fifth as far per step, for longer.
RETRY_PASSES = 8
RETRY_SHORTEN = 0.2
RETRY_MAX_ITER = 300
# One-sided misfit (m) above this fraction of (1 + chord): the cables cannot reach.
REACH_RTOL = 1e-9
# The one-sided least squares has settled when its steps are this fraction of the robot's size.
REACH_STEP_RTOL = 1e-9
# Elastic straight cables: Newton has converged when its step is this fraction of that size.
STEP_RTOL = 1e-12


@dataclass(frozen=True)
class PlatformFKResult(FKResult):
    """:class:`cdpr.forward.FKResult` of a platform robot.

    ``poses`` is (n, 6): [x, y, z, roll, pitch, yaw] (m, rad; R = Rz(yaw) Ry(pitch) Rx(roll),
    angles wrapped to (-pi, pi]); ``chord_length`` is |A_i - B_i|; ``residual_force`` the net
    force on the platform.

    Attributes (beyond FKResult's)
    ----------
    residual_moment : (n,) array, N m
        |sum_i (R b_i) x f_i + (R c) x W| about the platform's origin.
    """

    residual_moment: FloatArray


PLATFORM_FK_FIELDS = tuple(f.name for f in fields(PlatformFKResult))


def as_starts(initial_poses: ArrayLike | None, n: int) -> FloatArray | None:
    """(n, 6) starts from (3,), (6,), (n, 3) or (n, 6); three numbers mean zero orientation."""
    if initial_poses is None:
        return None
    try:
        array = np.asarray(initial_poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            "`initial_poses` must be an array of numbers of shape (6,) or (n, 6)"
        ) from None
    if array.ndim == 1 and array.shape[0] in (3, 6):
        array = np.broadcast_to(array, (n, array.shape[0]))
    if array.ndim != 2 or array.shape != (n, array.shape[1]) or array.shape[1] not in (3, 6):
        raise ValueError(
            f"`initial_poses` must have shape (6,) or ({n}, 6), one per row of "
            f"`cable_lengths`, got {array.shape}"
        )
    if array.shape[1] == 3:
        array = np.concatenate([array, np.zeros((n, 3))], axis=1)
    return array


def platform_forward_kinematics(
    robot: Robot,
    cable_lengths: ArrayLike,
    *,
    cable_model: str = DEFAULT_CABLE_MODEL,
    initial_poses: ArrayLike | None = None,
) -> PlatformFKResult:
    """Where a platform robot settles, and the cable forces, for given unstrained lengths.

    Parameters
    ----------
    robot : Robot
        With a ``platform``.
    cable_lengths : (m,) or (n, m) array, m
        Unstrained lengths L0.
    cable_model : {"catenary", "straight"}
        ``catenary``: the exact equilibrium of sagging cables. ``straight``: weightless straight
        cables; inextensible ones give the least-squares pose and the least-norm tensions that
        hold it (which may be negative), elastic ones the equilibrium with Hooke's stretch.
    initial_poses : (6,) or (n, 6) array, m and rad, optional
        Where each solve starts; a non-finite row, or none given, starts from the straight-cable
        least-squares pose.

    Returns
    -------
    PlatformFKResult
    """
    if robot.platform is None:
        raise ValueError("`robot` has no `platform`: use cdpr.forward.forward_kinematics")
    check_choice("cable_model", cable_model, CABLE_MODELS)
    lengths = as_cable_lengths(robot, cable_lengths)
    if robot.platform.is_point:
        raise ValueError(
            "`robot.platform` is a point (every attachment and the centre of mass at the "
            "origin): use cdpr.forward.forward_kinematics, which solves it as a point mass"
        )
    starts = as_starts(initial_poses, lengths.shape[0])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        parts = [
            _forward(
                robot,
                lengths[s : s + CHUNK_POSES],
                None if starts is None else starts[s : s + CHUNK_POSES],
                cable_model,
            )
            for s in range(0, max(lengths.shape[0], 1), CHUNK_POSES)
        ]
    return parts[0] if len(parts) == 1 else PlatformFKResult.concatenate(parts)


def with_zero_orientation(point: FKResult) -> PlatformFKResult:
    """A point platform's answer from the point mass's: its orientation is free, reported as
    zero where the row is solved (NaN where not), and the moments vanish."""
    columns = {f.name: getattr(point, f.name) for f in fields(point)}
    finite = np.isfinite(point.residual_force)
    columns["poses"] = np.concatenate(
        [point.poses, np.where(finite[:, None], 0.0, np.nan) * np.ones((1, 3))], axis=1
    )
    return PlatformFKResult(**columns, residual_moment=np.where(finite, 0.0, np.nan))


@dataclass
class _Solution:
    """Per-row answer of the valid rows."""

    p: FloatArray
    R: FloatArray
    H: FloatArray
    V: FloatArray
    status: np.ndarray
    effector_force: FloatArray  # (k, m) vertical force of each cable on B_i
    length_residual: FloatArray  # (k, m)
    wrench: FloatArray  # (k, 6) net force and moment
    floor: FloatArray | None = None  # (k, 2) catenary: the resolvable force and moment
    tension: FloatArray | None = None  # straight models: the tension along each cable


def _forward(
    robot: Robot, lengths: FloatArray, starts: FloatArray | None, cable_model: str
) -> PlatformFKResult:
    checkpoint()
    n, m = lengths.shape
    valid = np.all(np.isfinite(lengths) & (lengths > 0), axis=1)
    rows = np.flatnonzero(valid)
    status = np.full(n, STATUS_INVALID, dtype=STATUS_DTYPE)
    if not np.any(robot.weight_per_length > 0):
        cable_model = "straight"  # weightless cables hang straight
    L0 = lengths[rows]
    cables = Cables(
        L0,
        np.broadcast_to(robot.weight_per_length, L0.shape),
        np.broadcast_to(robot.inverse_stiffness, L0.shape),
    )
    elastic = cable_model == "straight" and bool(np.all(robot.inverse_stiffness > 0))
    start_lengths = L0
    if elastic:  # start where every cable is taut: the lengths stretched by an even share
        share = np.linalg.norm(robot.wrench) / m
        start_lengths = L0 * (1.0 + share * robot.inverse_stiffness)
    p, R = _start(robot, start_lengths, None if starts is None else starts[rows])
    if rows.size == 0:
        solution = None
    elif cable_model == "catenary":
        solution = _catenary(robot, cables, p, R)
    elif elastic:
        solution = _straight_elastic(robot, cables, p, R)
    else:
        solution = _straight_rigid(robot, cables, p, R)
    if solution is not None:
        status[rows] = solution.status
    return _assemble(robot, lengths, rows, status, solution)


def _start(
    robot: Robot, L0: FloatArray, starts: FloatArray | None
) -> tuple[FloatArray, FloatArray]:
    """The straight least-squares pose (to START_RTOL), or the given start where it is finite."""
    k = L0.shape[0]
    p = np.zeros((k, 3))
    R = np.broadcast_to(np.eye(3), (k, 3, 3)).copy()
    given = np.zeros(k, dtype=bool) if starts is None else np.all(np.isfinite(starts), axis=1)
    if starts is not None and np.any(given):
        p[given] = starts[given, :3]
        R[given] = rotation_matrices(starts[given, 3:])
    missing = np.flatnonzero(~given)
    if missing.size:
        p[missing], R[missing], _, _ = straight_pose(robot, L0[missing], rtol=START_RTOL)
    return p, R


def _catenary(robot: Robot, cables: Cables, p: FloatArray, R: FloatArray) -> _Solution:
    p1, R1, H0, V0 = first_order_start(robot, cables, p, R)
    result = catenary_newton(robot, cables, p1, R1, H0, V0)
    status = np.where(result.converged, STATUS_OK, STATUS_NOT_CONVERGED).astype(STATUS_DTYPE)
    failed = np.flatnonzero(~result.converged)
    if failed.size:
        sub = cables.take(failed)
        ps, Rs, _, _ = straight_pose(robot, sub.L0)
        p2, R2 = ps, Rs
        for _ in range(RETRY_PASSES):  # the linearised equilibrium, linearised again
            p2, R2, H2, V2 = first_order_start(robot, sub, p2, R2)
        again = catenary_newton(
            robot, sub, p2, R2, H2, V2, max_iter=RETRY_MAX_ITER, shorten=RETRY_SHORTEN
        )
        for name in (field.name for field in fields(again)):
            getattr(result, name)[failed] = getattr(again, name)
        status[failed[again.converged]] = STATUS_OK
        still = failed[~again.converged]
        if still.size and np.any(robot.inverse_stiffness == 0):
            status[still[_unreachable(robot, cables.take(still), ps[~again.converged])]] = (
                STATUS_UNREACHABLE
            )
    at = frame(robot, result.p, result.R)
    spanned = np.hypot(at.d + result.span_residual, at.dz + result.rise_residual)
    return _Solution(
        result.p,
        result.R,
        result.H,
        result.V,
        status,
        result.effector_force,
        at.chord - spanned,
        result.wrench,
        floor=result.floor,
    )


def _unreachable(robot: Robot, cables: Cables, p: FloatArray) -> np.ndarray:
    """Rows (k,) where no pose lets every inextensible cable span its chord: two anchors further
    apart than their cables and the platform between them can reach, or the one-sided least
    squares of chord - L0 over the rigid cables converges to a positive misfit."""
    rigid = robot.inverse_stiffness == 0
    # |A_i - A_j| <= L0_i + |b_i - b_j| + L0_j for every pair of cables that cannot stretch
    platform = robot.platform
    assert platform is not None
    apart = np.linalg.norm(robot.anchors[:, None] - robot.anchors[None], axis=2)
    spread = np.linalg.norm(platform.attachments[:, None] - platform.attachments[None], axis=2)
    pair = rigid[:, None] & rigid[None, :]
    gap = apart - spread - cables.L0[:, :, None] - cables.L0[:, None, :]
    apart_rows = np.any((gap > REACH_RTOL * (1.0 + apart)) & pair, axis=(1, 2))
    L0 = np.where(rigid, cables.L0, np.inf)
    p, R, converged, cost = straight_pose(robot, L0, p, rtol=REACH_STEP_RTOL, one_sided=True)
    chord = frame(robot, p, R).chord
    limit = REACH_RTOL * (1.0 + chord.max(axis=1))
    return np.asarray(apart_rows | (converged & (np.sqrt(cost) > limit)))


def _straight_forces(f: Frame, tension: FloatArray) -> FloatArray:
    return tension[..., None] * f.unit


def _straight_rigid(robot: Robot, cables: Cables, p: FloatArray, R: FloatArray) -> _Solution:
    """Inextensible straight cables: the least-squares pose and the least-norm tensions."""
    p, R, converged, _ = straight_pose(robot, cables.L0, p, R)
    f = frame(robot, p, R)
    A = f.wrench_matrix()
    tension = np.einsum("kim,ki->km", A, -_normal_solve(A, load(robot, f)))
    forces = _straight_forces(f, tension)
    wrench, _ = pose_system(robot, f, forces, np.zeros((*tension.shape, 3, 3)))
    status = np.where(converged, STATUS_OK, STATUS_NOT_CONVERGED).astype(STATUS_DTYPE)
    return _Solution(
        p, R, tension * f.d / f.chord, tension * f.dz / f.chord, status,
        forces[..., 2], f.chord - cables.L0, wrench, tension=tension,
    )  # fmt: skip


def _normal_solve(A: FloatArray, rhs: FloatArray) -> FloatArray:
    """y (k, 6) with (A A^T) y = rhs."""
    return solve6(A @ np.swapaxes(A, 1, 2), rhs)


def _straight_elastic(robot: Robot, cables: Cables, p: FloatArray, R: FloatArray) -> _Solution:
    """Elastic straight cables: tension EA (chord / L0 - 1) where taut, 0 where slack; Newton
    on the pose with the cables' stiffness, steps limited as in the catenary's."""
    stiffness = 1.0 / robot.inverse_stiffness
    k = p.shape[0]
    converged = np.zeros(k, dtype=bool)
    size = 1.0 + float(np.max(np.abs(robot.anchors)))
    running = np.ones(k, dtype=bool)
    p, R = p.copy(), R.copy()
    for iteration in range(4 * NEWTON_MAX_ITER):
        rows = np.flatnonzero(running)
        if rows.size == 0:
            break
        f = frame(robot, p[rows], R[rows])
        L0 = cables.L0[rows]
        tension = np.maximum(stiffness * (f.chord / L0 - 1.0), 0.0)
        u = f.unit
        axial = np.where(tension > 0, stiffness / L0, 0.0) - tension / f.chord
        K = axial[..., None, None] * np.einsum("kmi,kmj->kmij", u, u) + (tension / f.chord)[
            ..., None, None
        ] * np.eye(3)
        wrench, S = pose_system(robot, f, _straight_forces(f, tension), K)
        step = solve6(S, wrench)
        # a cable that goes slack and taut by turns: shorter steps after the first half
        fraction = 1.0 if iteration < 2 * NEWTON_MAX_ITER else RETRY_SHORTEN
        ratio = limit_ratio(step, f, np.ones(rows.size), fraction)
        good = np.all(np.isfinite(step), axis=1) & np.isfinite(ratio)
        small = np.linalg.norm(step[:, :3], axis=1) + size * np.linalg.norm(step[:, 3:], axis=1)
        done = good & (small <= STEP_RTOL * size)
        converged[rows[done]] = True
        move = rows[good]
        p[move] += ratio[good, None] * step[good, :3]
        R[move] = turn(R[move], ratio[good, None] * step[good, 3:])
        running[rows[done | ~good]] = False
    f = frame(robot, p, R)
    tension = np.maximum(stiffness * (f.chord / cables.L0 - 1.0), 0.0)
    forces = _straight_forces(f, tension)
    wrench, _ = pose_system(robot, f, forces, np.zeros((*tension.shape, 3, 3)))
    stretched = cables.L0 * (1.0 + tension * robot.inverse_stiffness)
    status = np.where(converged, STATUS_OK, STATUS_NOT_CONVERGED).astype(STATUS_DTYPE)
    return _Solution(
        p, R, tension * f.d / f.chord, tension * f.dz / f.chord, status,
        forces[..., 2], f.chord - stretched, wrench, tension=tension,
    )  # fmt: skip


def _assemble(
    robot: Robot,
    lengths: FloatArray,
    rows: np.ndarray,
    status: np.ndarray,
    solution: _Solution | None,
) -> PlatformFKResult:
    n, m = lengths.shape
    per_cable = (
        "chord_length",
        "sag_length",
        "length_residual",
        "horizontal_tension",
        "vertical_force",
        "tension_anchor",
        "tension_effector",
    )
    out = {name: np.full((n, m), np.nan) for name in per_cable}
    poses = np.full((n, 6), np.nan)
    residual_force = np.full(n, np.nan)
    residual_moment = np.full(n, np.nan)
    within = np.zeros(n, dtype=bool)
    if solution is not None and rows.size:
        s = solution
        L0 = lengths[rows]
        f = frame(robot, s.p, s.R)
        force = np.linalg.norm(s.wrench[:, :3], axis=1)
        moment = np.linalg.norm(s.wrench[:, 3:], axis=1)
        local = status[rows].copy()
        if s.floor is not None:  # the catenary: converged rows must meet the contract too
            platform = robot.platform
            assert platform is not None
            reach = 1.0 + float(np.linalg.norm(platform.attachments, axis=1).max())
            allowed = FORCE_TOLERANCE * (1.0 + np.linalg.norm(robot.wrench))
            balanced = (
                (force <= allowed + 2.0 * s.floor[:, 0])
                & (moment <= allowed * reach + 2.0 * s.floor[:, 1])
                & np.all(np.abs(s.length_residual) <= CLOSURE_TOLERANCE * (1.0 + f.chord), axis=1)
            )
            local[(local == STATUS_OK) & ~balanced] = STATUS_NOT_CONVERGED
            status[rows] = local
        ok = local == STATUS_OK
        keep = rows[ok]
        H, V = s.H[ok], s.V[ok]
        w = np.broadcast_to(robot.weight_per_length, L0.shape)[ok]
        if s.tension is None:
            t_min, t_max = catenary.tension_extremes(H, V, L0[ok], w)
            anchor, effector = np.hypot(H, V), np.hypot(H, s.effector_force[ok])
        else:
            t_min = t_max = anchor = effector = s.tension[ok]
        low, high = (float(x) for x in robot.tension_limits)
        tol = LIMITS_RTOL * (1.0 + high)
        within[keep] = np.all((t_min >= low - tol) & (t_max <= high + tol), axis=1)
        if keep.size:
            angles = wrap_angles(Rotation.from_matrix(s.R[ok]).as_euler("xyz"))
            poses[keep] = np.concatenate([s.p[ok], angles], axis=1)
        out["chord_length"][keep] = f.chord[ok]
        out["sag_length"][keep] = L0[ok] - f.chord[ok]
        out["length_residual"][keep] = s.length_residual[ok]
        out["horizontal_tension"][keep] = H
        out["vertical_force"][keep] = V
        out["tension_anchor"][keep] = anchor
        out["tension_effector"][keep] = effector
        residual_force[keep] = force[ok]
        residual_moment[keep] = moment[ok]
    return PlatformFKResult(
        poses=poses,
        status=status,
        cable_length=lengths,
        residual_force=residual_force,
        within_limits=within,
        residual_moment=residual_moment,
        **out,
    )
