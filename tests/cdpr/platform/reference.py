"""An independent, slow, per-pose reference for rigid-platform statics.

Written apart from the vectorised code (``cdpr.platform``, ``cdpr.bounded``, ``cdpr.coupled``):
one pose at a time, the orientation from ``scipy.spatial.transform.Rotation``, the tensions by
``scipy.optimize.linprog`` and ``minimize``, each catenary by ``fsolve`` on Irvine's two
equations (the point mass's reference, tests/cdpr/reference.py). It uses only the robot's data
(anchors, platform, cable values, limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, minimize
from scipy.spatial.transform import Rotation

from cdpr.robot import Robot
from tests.cdpr import reference as point_reference


@dataclass(frozen=True)
class PlatformPose:
    """One pose: world attachment points B (m, 3), arms R b (m, 3), the load (6,)."""

    attachment: np.ndarray
    arms: np.ndarray
    load: np.ndarray


def platform_pose(robot: Robot, pose: np.ndarray) -> PlatformPose:
    assert robot.platform is not None
    pose = np.asarray(pose, dtype=float)
    if pose.size == 3:
        pose = np.concatenate([pose, np.zeros(3)])
    rotation = Rotation.from_euler("xyz", pose[3:]).as_matrix()
    arms = np.array([rotation @ b for b in robot.platform.attachments])
    weight = np.array([0.0, 0.0, -robot.end_effector_mass * robot.gravity]) + robot.external_force
    lever = rotation @ robot.platform.center_of_mass
    load = np.concatenate([weight, np.cross(lever, weight)])
    return PlatformPose(attachment=pose[:3] + arms, arms=arms, load=load)


def wrench_matrix(robot: Robot, pose: np.ndarray) -> np.ndarray:
    """6 x m: column i = [u_i; (R b_i) x u_i], u_i the unit vector from B_i to A_i."""
    state = platform_pose(robot, pose)
    columns = []
    for anchor, point, arm in zip(robot.anchors, state.attachment, state.arms, strict=True):
        chord = anchor - point
        unit = chord / np.linalg.norm(chord)
        columns.append(np.concatenate([unit, np.cross(arm, unit)]))
    return np.array(columns).T


def straight_tensions(robot: Robot, pose: np.ndarray, method: str) -> np.ndarray | None:
    """lp (least sum, then least norm among the least sums) or min_norm; None if infeasible."""
    matrix = wrench_matrix(robot, pose)
    rhs = -platform_pose(robot, pose).load
    low, high = (float(v) for v in robot.tension_limits)
    m = robot.n_cables
    bounds = [(low, high)] * m
    lp = linprog(np.ones(m), A_eq=matrix, b_eq=rhs, bounds=bounds, method="highs")
    if lp.status != 0:
        return None
    constraints = [{"type": "eq", "fun": lambda t: matrix @ t - rhs, "jac": lambda t: matrix}]
    if method == "lp":
        best = float(lp.fun)
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda t: np.array([best * (1 + 1e-11) - np.sum(t)]),
                "jac": lambda t: -np.ones((1, m)),
            }
        )
    else:
        assert method == "min_norm"
    result = minimize(
        lambda t: 0.5 * t @ t,
        lp.x,
        jac=lambda t: t,
        method="SLSQP",
        bounds=bounds,
        constraints=constraints,
        options={"ftol": 1e-15, "maxiter": 500},
    )
    extra = (np.ones((1, m)), np.array([float(lp.fun)])) if method == "lp" else None
    return _least_norm_on_face(result.x, matrix, rhs, low, high, extra)


def _least_norm_on_face(
    t: np.ndarray,
    matrix: np.ndarray,
    rhs: np.ndarray,
    low: float,
    high: float,
    extra: tuple[np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    """SLSQP's answer made exact: the bounds it reached held fixed, the least-norm tensions of
    the others by the KKT system of the equality constraints (and ``extra`` ones)."""
    rows, values = matrix, rhs
    if extra is not None:
        rows, values = np.vstack([matrix, extra[0]]), np.concatenate([rhs, extra[1]])
    at_low = t <= low + 1e-5
    at_high = t >= high - 1e-5
    fixed = at_low | at_high
    fixed_value = np.where(at_low, low, high)
    free = ~fixed
    k, n_free = rows.shape[0], int(free.sum())
    kkt = np.zeros((n_free + k, n_free + k))
    kkt[:n_free, :n_free] = np.eye(n_free)
    kkt[:n_free, n_free:] = rows[:, free].T
    kkt[n_free:, :n_free] = rows[:, free]
    right = np.concatenate([np.zeros(n_free), values - rows[:, fixed] @ fixed_value[fixed]])
    solution = np.linalg.lstsq(kkt, right, rcond=None)[0]
    exact = np.where(fixed, fixed_value, 0.0)
    exact[free] = solution[:n_free]
    assert np.all(exact >= low - 1e-9) and np.all(exact <= high + 1e-9), exact
    assert np.max(np.abs(matrix @ exact - rhs)) <= 1e-9 * (1.0 + np.max(np.abs(rhs)))
    return exact


catenary = point_reference.catenary_from_horizontal  # (V, L0) from H by fsolve


@dataclass(frozen=True)
class CableSpans:
    """Per cable: horizontal span d, rise h, horizontal unit e toward the anchor (3,)."""

    d: np.ndarray
    h: np.ndarray
    e: np.ndarray
    chord: np.ndarray


def spans(robot: Robot, pose: np.ndarray) -> CableSpans:
    state = platform_pose(robot, pose)
    vectors = robot.anchors - state.attachment
    d = np.hypot(vectors[:, 0], vectors[:, 1])
    e = np.column_stack([vectors[:, 0] / d, vectors[:, 1] / d, np.zeros(len(d))])
    return CableSpans(d=d, h=vectors[:, 2], e=e, chord=np.linalg.norm(vectors, axis=1))


def decoupled_lengths(robot: Robot, pose: np.ndarray, method: str) -> np.ndarray | None:
    """Unstrained lengths L0 (m,) by the seed's rule: H_i = t_i d_i / chord_i, then fsolve."""
    tensions = straight_tensions(robot, pose, method)
    if tensions is None:
        return None
    geometry = spans(robot, pose)
    w, inv_ea = robot.weight_per_length, robot.inverse_stiffness
    return np.array(
        [
            catenary(t * d / c, d, h, wi, ki)[1]
            for t, d, h, c, wi, ki in zip(
                tensions, geometry.d, geometry.h, geometry.chord, w, inv_ea, strict=True
            )
        ]
    )


def cable_forces(robot: Robot, pose: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forces (m, 3) of the catenaries of horizontal forces H on B_i, and their L0 (m,)."""
    geometry = spans(robot, pose)
    w, inv_ea = robot.weight_per_length, robot.inverse_stiffness
    forces, lengths = [], []
    for i in range(robot.n_cables):
        V, L0 = catenary(H[i], geometry.d[i], geometry.h[i], w[i], inv_ea[i])
        forces.append(H[i] * geometry.e[i] + np.array([0.0, 0.0, V - w[i] * L0]))
        lengths.append(L0)
    return np.array(forces), np.array(lengths)


def wrench_residual(robot: Robot, pose: np.ndarray, H: np.ndarray) -> tuple[float, np.ndarray]:
    """|sum of cable forces and moments + load| (6-vector norm) for horizontal forces H, and L0."""
    state = platform_pose(robot, pose)
    forces, lengths = cable_forces(robot, pose, H)
    total = np.concatenate([forces.sum(axis=0), np.sum(np.cross(state.arms, forces), axis=0)]) + (
        state.load
    )
    return float(np.linalg.norm(total)), lengths


def coupled_tensions(
    robot: Robot, pose: np.ndarray, method: str, start: np.ndarray
) -> np.ndarray | None:
    """Coupled statics by SLSQP over H from ``start``: the method's objective on the tensions
    at B_i, subject to the six equilibrium equations and the tension limits at B_i. None unless
    SLSQP ends (converged, or stalled at its line search) on a balanced point."""
    state = platform_pose(robot, pose)
    low, high = (float(v) for v in robot.tension_limits)
    cache: dict[bytes, np.ndarray] = {}

    def forces(H: np.ndarray) -> np.ndarray:
        key = H.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = cable_forces(robot, pose, H)[0]
        return cache[key]

    def effector(H: np.ndarray) -> np.ndarray:
        return np.linalg.norm(forces(H), axis=1)

    def equilibrium(H: np.ndarray) -> np.ndarray:
        f = forces(H)
        return np.concatenate([f.sum(axis=0), np.sum(np.cross(state.arms, f), axis=0)]) + (
            state.load
        )

    def objective(H: np.ndarray) -> float:
        t = effector(H)
        return float(np.sum(t)) if method == "lp" else 0.5 * float(t @ t)

    result = minimize(
        objective,
        start,
        method="SLSQP",
        bounds=[(1e-3, high)] * robot.n_cables,
        constraints=[
            {"type": "eq", "fun": equilibrium},
            {"type": "ineq", "fun": lambda H: effector(H) - low},
        ],
        options={"ftol": 1e-12, "maxiter": 600},
    )
    balanced = np.linalg.norm(equilibrium(result.x)) <= 1e-6 * (1.0 + abs(state.load[2]))
    if result.status not in (0, 8) or not balanced:
        return None
    return effector(result.x)
