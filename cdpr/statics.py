"""Inverse kinematics with sagging cables: tensions, unstrained cable lengths and sag.

``statics="decoupled"`` is the seed paper's method: tensions from the straight model, then each
cable keeps the horizontal part of its tension and the catenary gives its length. The vertical
equilibrium then holds only approximately, and the residual force on P is reported.
``statics="coupled"`` is exact: the cable forces on P are tangent to their catenaries, and the
horizontal forces H_i are found by sequential linearisation, each step solving the same bounded
problem as the straight model (one exact one-dimensional problem per pose for 4 cables).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from cdpr import catenary
from cdpr.cancel import StopReason, cancellable, checkpoint
from cdpr.compiled import switch as compiled
from cdpr.coupled import coupled_horizontal_forces
from cdpr.geometry import VERTICAL_SPAN, CableGeometry, as_poses
from cdpr.ik_result import IK_CABLE_COLUMNS, IK_COLUMNS, IK_FIELDS, IKResult
from cdpr.options import CABLE_MODELS, STATICS, IKOptions, TensionMethod
from cdpr.platform.geometry import robot_geometry
from cdpr.platform.pose import robot_poses
from cdpr.robot import Robot
from cdpr.status import STATUS_DTYPE, STATUS_INVALID, STATUS_NOT_CONVERGED, STATUS_OK
from cdpr.tension import distribute_on
from cdpr.types import FloatArray

__all__ = [
    "CABLE_MODELS",
    "IK_CABLE_COLUMNS",
    "IK_COLUMNS",
    "IK_FIELDS",
    "STATICS",
    "IKOptions",
    "IKResult",
    "cable_curves",
    "inverse_kinematics",
]

CHUNK_POSES = 16_384


def inverse_kinematics(
    robot: Robot,
    poses: ArrayLike,
    *,
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
    should_stop: StopReason | None = None,
) -> IKResult:
    """Cable lengths and tensions for end-effector positions.

    Parameters
    ----------
    robot : Robot
    poses : (3,) or (n, 3) array, m; for a platform robot also (6,) or (n, 6), m and rad
        (x, y, z, roll, pitch, yaw: :mod:`cdpr.platform.pose`; three numbers are zero
        orientation).
    cable_model : {"catenary", "straight"}, optional
        Default (None): :data:`cdpr.options.DEFAULT_CABLE_MODEL`, ``catenary``.
    tension_method : {"lp", "min_norm", "closed_form"}, optional
        Default (None): :data:`cdpr.options.DEFAULT_TENSION_METHOD`, ``lp``.
    statics : {"decoupled", "coupled"}, optional
        Default (None): :data:`cdpr.options.DEFAULT_STATICS`, ``decoupled``. Ignored for the
        straight model, where both are the same.
    should_stop : callable, optional
        Asked between blocks of poses and inside the long loops: None to go on, or a reason
        to stop, raised as :class:`cdpr.cancel.Cancelled` (a deadline, a caller gone away).
        Without it, a ``should_stop`` set by an enclosing :func:`cdpr.cancel.cancellable`
        still applies.

    Returns
    -------
    IKResult
    """
    if should_stop is not None:
        with cancellable(should_stop):
            return inverse_kinematics(
                robot,
                poses,
                cable_model=cable_model,
                tension_method=tension_method,
                statics=statics,
            )
    chosen = IKOptions.of(cable_model=cable_model, tension_method=tension_method, statics=statics)
    # The vectorised code evaluates branches everywhere and selects with np.where; values of
    # unselected branches may overflow for extreme cables. Failures are reported as statuses.
    points = robot_poses(robot, poses)
    if points.shape[0] <= CHUNK_POSES and compiled.enabled():
        # One block straight into the compiled kernel (it sets no floating-point flags).
        found = _compiled_ik(robot, points, chosen)
        if found is not None:
            return found
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        if points.shape[0] <= CHUNK_POSES:
            return _inverse_kinematics(robot, points, chosen)
        # Poses are independent; blocks of CHUNK_POSES keep the intermediate (n, m) arrays in
        # cache (docs/benchmarks.md has the gain over one block).
        # Between blocks (and inside the long loops) the caller may stop it (cdpr.cancel).
        parts = []
        for start in range(0, points.shape[0], CHUNK_POSES):
            checkpoint()
            parts.append(_inverse_kinematics(robot, points[start : start + CHUNK_POSES], chosen))
        return IKResult.concatenate(parts)


def _inverse_kinematics(robot: Robot, poses: ArrayLike, options: IKOptions) -> IKResult:
    if compiled.enabled() and robot.platform is None:
        found = _compiled_ik(robot, as_poses(poses), options)
        if found is not None:
            return found
    geometry = robot_geometry(robot, poses)
    method = options.method
    if options.cable_model == "straight":
        return _straight(robot, geometry, method, stretch=False)
    if not np.any(robot.weight_per_length > 0):
        # Weightless cables hang straight; an elastic one is stretched by its tension.
        return _straight(robot, geometry, method, stretch=True)
    if options.statics == "decoupled":
        return _decoupled(robot, geometry, method)
    return _coupled(robot, geometry, method)


def _compiled_ik(robot: Robot, points: FloatArray, options: IKOptions) -> IKResult | None:
    """The compiled kernels' result (:mod:`cdpr.compiled.ik`), None where they do not apply."""
    if robot.platform is not None:
        return None
    from cdpr.compiled import ik

    return ik.inverse_kinematics(robot, points, options)


def _straight(
    robot: Robot, geometry: CableGeometry, method: TensionMethod, *, stretch: bool
) -> IKResult:
    result = distribute_on(robot, geometry, method)
    tau = result.tensions
    chord = geometry.chord_length
    length = chord / (1.0 + tau * robot.inverse_stiffness) if stretch else chord
    ratio_h = geometry.horizontal_distance / np.where(chord > 0, chord, 1.0)
    ratio_v = geometry.height / np.where(chord > 0, chord, 1.0)
    return _assemble(
        geometry,
        result.status,
        cable_length=np.where(np.isfinite(tau), length, np.nan),
        max_deflection=np.where(np.isfinite(tau), 0.0, np.nan),
        horizontal=tau * ratio_h,
        vertical=tau * ratio_v,
        tension_anchor=tau,
        tension_effector=tau,
        residual=result.residual,
        residual_moment=geometry.residual_moment(robot, tau[..., None] * geometry.unit),
    )


def _decoupled_cables(
    robot: Robot,
    geometry: CableGeometry,
    rows: np.ndarray,
    tau: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """(H, V, L0, converged) of every cable of the poses ``rows`` for straight tensions tau."""
    n, m = tau.shape
    d = geometry.horizontal_distance[rows]
    h = geometry.height[rows]
    chord = geometry.chord_length[rows]
    w = np.broadcast_to(robot.weight_per_length, (n, m))
    inv_ea = np.broadcast_to(robot.inverse_stiffness, (n, m))
    H = tau * d / chord
    sloped = d > VERTICAL_SPAN
    sol = catenary.solve_given_horizontal(
        np.where(sloped & (H > 0), H, 1.0), np.where(sloped, d, 1.0), h, w, inv_ea
    )
    V, L0 = sol.vertical_force, sol.cable_length
    converged = sol.converged & (H > 0) | ~sloped
    if np.any(~sloped):
        # A vertical cable: H = 0, and its tension at P is the straight-model tension.
        L0_vertical = catenary.vertical_cable_length(tau, h, w, inv_ea)
        L0 = np.where(sloped, L0, L0_vertical)
        V = np.where(sloped, V, tau + w * L0_vertical)
    massless = w == 0
    if np.any(massless):
        # A weightless cable is straight, stretched by its tension.
        L0 = np.where(massless, chord / (1.0 + tau * inv_ea), L0)
        V = np.where(massless, tau * h / chord, V)
        converged = converged | massless
    return H, V, L0, converged


def _decoupled(robot: Robot, geometry: CableGeometry, method: TensionMethod) -> IKResult:
    result = distribute_on(robot, geometry, method)
    status = result.status.copy()
    n, m = geometry.chord_length.shape
    rows = np.flatnonzero(status == STATUS_OK)
    out = {key: np.full((n, m), np.nan) for key in ("H", "V", "L0")}
    if rows.size:
        H, V, L0, converged = _decoupled_cables(robot, geometry, rows, result.tensions[rows])
        failed = ~np.all(converged, axis=1)
        status[rows[failed]] = STATUS_NOT_CONVERGED
        out["H"][rows], out["V"][rows], out["L0"][rows] = H, V, L0
    return _from_catenary(robot, geometry, status, out["H"], out["V"], out["L0"])


def _from_catenary(
    robot: Robot,
    geometry: CableGeometry,
    status: np.ndarray,
    H: FloatArray,
    V: FloatArray,
    L0: FloatArray,
) -> IKResult:
    ok = status == STATUS_OK
    if not np.all(ok):
        H = np.where(ok[:, None], H, np.nan)
        V = np.where(ok[:, None], V, np.nan)
        L0 = np.where(ok[:, None], L0, np.nan)
    w = robot.weight_per_length
    inv_ea = robot.inverse_stiffness
    effector_force = V - w * L0
    # Horizontal pull H along (dx, dy)/d toward each anchor, vertical V - w L0 upward.
    pull = H / np.where(geometry.horizontal_distance > 0, geometry.horizontal_distance, np.inf)
    force_x = np.sum(pull * geometry.dx, axis=1) + robot.wrench[0]
    force_y = np.sum(pull * geometry.dy, axis=1) + robot.wrench[1]
    force_z = np.sum(effector_force, axis=1) + robot.wrench[2]
    residual_force = np.sqrt(force_x * force_x + force_y * force_y + force_z * force_z)
    if geometry.lever_arms is None:
        residual_moment = np.where(np.isfinite(residual_force), 0.0, np.nan)
    else:
        forces = np.stack([pull * geometry.dx, pull * geometry.dy, effector_force], axis=-1)
        residual_moment = geometry.residual_moment(robot, forces)
    with np.errstate(invalid="ignore"):
        deflection = catenary.max_deflection(
            H, V, L0, geometry.horizontal_distance, geometry.height, w, inv_ea
        )
    return _assemble(
        geometry,
        status,
        cable_length=L0,
        max_deflection=deflection,
        horizontal=H,
        vertical=V,
        tension_anchor=np.sqrt(H * H + V * V),
        tension_effector=np.sqrt(H * H + effector_force * effector_force),
        residual=residual_force,
        residual_moment=residual_moment,
    )


def _assemble(
    geometry: CableGeometry,
    status: np.ndarray,
    *,
    cable_length: FloatArray,
    max_deflection: FloatArray,
    horizontal: FloatArray,
    vertical: FloatArray,
    tension_anchor: FloatArray,
    tension_effector: FloatArray,
    residual: FloatArray,
    residual_moment: FloatArray,
) -> IKResult:
    ok = (status == STATUS_OK)[:, None]
    chord = np.where(ok, geometry.chord_length, np.nan)
    if np.all(ok):
        return IKResult(
            poses=geometry.poses,
            status=status,
            chord_length=chord,
            cable_length=cable_length,
            sag_length=cable_length - chord,
            max_deflection=max_deflection,
            horizontal_tension=horizontal,
            vertical_force=vertical,
            tension_anchor=tension_anchor,
            tension_effector=tension_effector,
            residual_force=residual,
            residual_moment=residual_moment,
        )
    return IKResult(
        poses=geometry.poses,
        status=status,
        chord_length=chord,
        cable_length=np.where(ok, cable_length, np.nan),
        sag_length=np.where(ok, cable_length - chord, np.nan),
        max_deflection=np.where(ok, max_deflection, np.nan),
        horizontal_tension=np.where(ok, horizontal, np.nan),
        vertical_force=np.where(ok, vertical, np.nan),
        tension_anchor=np.where(ok, tension_anchor, np.nan),
        tension_effector=np.where(ok, tension_effector, np.nan),
        residual_force=np.where(ok[:, 0], residual, np.nan),
        residual_moment=np.where(ok[:, 0], residual_moment, np.nan),
    )


def _coupled(robot: Robot, geometry: CableGeometry, method: TensionMethod) -> IKResult:
    """Exact statics by sequential linearisation in the horizontal forces H (n, m).

    Each step linearises the vertical force on P, V_i - w L0_i, the end-effector tensions and
    the catenary tension extremes in H_i about the current iterate, and solves the resulting
    bounded problem exactly; at a fixed point the linearisation is exact, so equilibrium holds
    to rounding and the step is optimal for the chosen method.
    """
    n, m = geometry.chord_length.shape
    status = np.where(geometry.valid, STATUS_OK, STATUS_INVALID).astype(STATUS_DTYPE)
    H_all = np.full((n, m), np.nan)
    V_all = np.full((n, m), np.nan)
    L0_all = np.full((n, m), np.nan)
    rows = np.flatnonzero(geometry.valid)
    if rows.size:
        H, V, L0, sub_status = coupled_horizontal_forces(robot, geometry, rows, method)
        status[rows] = sub_status
        H_all[rows], V_all[rows], L0_all[rows] = H, V, L0
    return _from_catenary(robot, geometry, status, H_all, V_all, L0_all)


def cable_curves(robot: Robot, result: IKResult, n_points: int = 50) -> FloatArray:
    """World coordinates of points along every cable, from the end effector to the anchor.

    Parameters
    ----------
    robot : Robot
    result : IKResult
        From :func:`inverse_kinematics` for ``robot``.
    n_points : int
        Points per cable, >= 2.

    Returns
    -------
    (n, m, n_points, 3) array, m
        NaN for poses whose status is not ``ok``. Straight cables are their chords.
    """
    geometry = robot_geometry(robot, result.poses)
    x, z = catenary.profile(
        result.horizontal_tension,
        result.vertical_force,
        result.cable_length,
        robot.weight_per_length,
        robot.inverse_stiffness,
        n_points,
    )
    horizontal = geometry.horizontal_unit[:, :, None, :]  # (n, m, 1, 3)
    start = geometry.effector_points[:, :, None, :]  # (n, m, 1, 3)
    points = start + x[..., None] * horizontal
    points[..., 2] += z
    # Weightless or vertical cables: the profile degenerates, the chord is exact.
    fraction = np.linspace(0.0, 1.0, n_points)[None, None, :, None]
    chord = start + fraction * geometry.vectors[:, :, None, :]
    straight = (robot.weight_per_length[None, :] == 0) | (
        geometry.horizontal_distance <= VERTICAL_SPAN
    )
    straight = straight | np.all(result.max_deflection == 0, axis=1)[:, None]
    points = np.where(straight[:, :, None, None], chord, points)
    points[~result.ok] = np.nan
    return points
