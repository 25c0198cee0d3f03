"""Numerics of a platform's forward kinematics (:mod:`cdpr.platform.forward`), vectorised.

The unknowns of a row are the platform's pose (its origin p and rotation R) and every cable's
(H_i, V_i); the equations are each catenary's closure from its anchor A_i to B_i = p + R b_i
(two per cable) and the balance of force and moment on the platform (six): 6 + 2m in 6 + 2m.

A pose step is dq = (dp, dphi), dphi a small rotation in the world frame (R <- exp([dphi]) R),
which moves B_i by E_i dq = dp + dphi x a_i, a_i = R b_i. Each cable's 2 x 2 block in (H_i, V_i)
depends on the pose only, so it is eliminated as in the point mass
(:mod:`cdpr.forward.newton`): with K_i the cable's 3 x 3 stiffness at B_i, the Newton step
solves the 6 x 6 system

    (sum_i E_i^T K_i E_i - G) dq = r - sum_i E_i^T C_i^T J_i^-1 g_i,

r = [force; moment] the net wrench on the platform, g_i the cable's closure residuals, J_i their
Jacobian in (H_i, V_i), C_i = [e_i 0; 0 1] (e_i the horizontal unit vector toward the anchor) and
G = sum_i [f_i]x [a_i]x + [W]x [R c]x the turning of the arms under the cable forces f_i and the
load W. The cost is linear in m.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cdpr import catenary
from cdpr.cancel import checkpoint
from cdpr.forward.chords import Cables
from cdpr.forward.newton import CLOSURE_RTOL, FORCE_RTOL, MAX_MOVE, NEWTON_MAX_ITER
from cdpr.forward.straight import trilateration
from cdpr.robot import Robot
from cdpr.types import FloatArray

# A Newton step never turns the platform by more than this (rad).
MAX_TURN = 0.25
# Gauss-Newton of the straight least-squares pose.
STRAIGHT_MAX_ITER = 60
# Newton on the redundant tensions of the start (m > 6), and its halvings to keep them positive.
COMPATIBLE_MAX_ITER = 30
COMPATIBLE_HALVINGS = 30


@dataclass(frozen=True)
class Frame:
    """Straight geometry of k poses: lever arms and the chords from every B_i to its anchor."""

    arms: FloatArray  # (k, m, 3) R b_i
    mass_arm: FloatArray  # (k, 3) R c
    dx: FloatArray  # (k, m) components of A_i - B_i
    dy: FloatArray
    dz: FloatArray
    d: FloatArray  # horizontal span
    chord: FloatArray
    ex: FloatArray  # horizontal unit vector toward the anchor
    ey: FloatArray

    @property
    def unit(self) -> FloatArray:
        """(k, m, 3) u_i = (A_i - B_i) / |A_i - B_i|."""
        return np.stack([self.dx, self.dy, self.dz], axis=-1) / self.chord[..., None]

    def wrench_matrix(self) -> FloatArray:
        """(k, 6, m) straight wrench matrix, columns [u_i; a_i x u_i]."""
        u = self.unit
        return np.concatenate(
            [np.swapaxes(u, 1, 2), np.swapaxes(np.cross(self.arms, u), 1, 2)], axis=1
        )


def frame(robot: Robot, p: FloatArray, R: FloatArray) -> Frame:
    """The :class:`Frame` of poses (p (k, 3), R (k, 3, 3))."""
    platform = robot.platform
    assert platform is not None
    arms = np.einsum("kij,mj->kmi", R, platform.attachments)
    mass_arm = R @ platform.center_of_mass
    vectors = robot.anchors[None] - (p[:, None, :] + arms)
    dx, dy, dz = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    d = np.sqrt(dx * dx + dy * dy)
    safe = np.where(d > 0, d, np.inf)
    return Frame(arms, mass_arm, dx, dy, dz, d, np.sqrt(d * d + dz * dz), dx / safe, dy / safe)


def load(robot: Robot, f: Frame) -> FloatArray:
    """(k, 6) [W; (R c) x W]: the load on the platform about its origin."""
    W = np.broadcast_to(robot.wrench, f.mass_arm.shape)
    return np.concatenate([W, np.cross(f.mass_arm, W)], axis=1)


def turn(R: FloatArray, rotation_vector: FloatArray) -> FloatArray:
    """exp([phi]) R for world-frame rotation vectors phi (k, 3)."""
    return Rotation.from_rotvec(rotation_vector).as_matrix() @ R


def _skew(v: FloatArray) -> FloatArray:
    out = np.zeros((*v.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def pose_system(
    robot: Robot, f: Frame, forces: FloatArray, stiffness: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The net wrench r (k, 6) on the platform and its stiffness S = -dr/dq (k, 6, 6).

    Parameters
    ----------
    forces : (k, m, 3) array, N
        Each cable's force on its attachment point B_i.
    stiffness : (k, m, 3, 3) array, N/m
        K_i = -d f_i / d B_i with each cable kept on its own equations.
    """
    W = robot.wrench
    arms = f.arms
    r = np.concatenate(
        [
            forces.sum(axis=1) + W,
            np.cross(arms, forces).sum(axis=1) + np.cross(f.mass_arm, W),
        ],
        axis=1,
    )
    skew = _skew(arms)
    K_skew = stiffness @ skew
    k = arms.shape[0]
    S = np.empty((k, 6, 6))
    S[:, :3, :3] = stiffness.sum(axis=1)
    S[:, :3, 3:] = -K_skew.sum(axis=1)
    S[:, 3:, :3] = (skew @ stiffness).sum(axis=1)
    # G = sum_i [f_i]x [a_i]x + [W]x [R c]x, with [f]x [a]x = a f^T - (f . a) I
    G = np.einsum("kmi,kmj->kij", arms, forces) + np.einsum("ki,j->kij", f.mass_arm, W)
    trace = np.einsum("kmi,kmi->k", arms, forces) + f.mass_arm @ W
    G -= trace[:, None, None] * np.eye(3)
    S[:, 3:, 3:] = -(skew @ K_skew).sum(axis=1) - G
    return r, S


def lift(f: Frame, v: FloatArray) -> FloatArray:
    """sum_i E_i^T v_i = [sum v_i; sum a_i x v_i] (k, 6) of per-cable vectors v (k, m, 3)."""
    return np.concatenate([v.sum(axis=1), np.cross(f.arms, v).sum(axis=1)], axis=1)


def moves(f: Frame, step: FloatArray) -> FloatArray:
    """E_i dq = dp + dphi x a_i (k, m, 3): how a pose step moves every attachment point."""
    return step[:, None, :3] + np.cross(step[:, None, 3:], f.arms)


def solve6(S: FloatArray, rhs: FloatArray) -> FloatArray:
    """x (k, 6) with S x = rhs; NaN rows where S is singular."""
    out = np.full(rhs.shape, np.nan)
    finite = np.all(np.isfinite(S), axis=(1, 2)) & np.all(np.isfinite(rhs), axis=1)
    if not np.any(finite):
        return out
    try:
        out[finite] = np.linalg.solve(S[finite], rhs[finite][..., None])[..., 0]
    except np.linalg.LinAlgError:
        for row in np.flatnonzero(finite):
            try:
                out[row] = np.linalg.solve(S[row], rhs[row])
            except np.linalg.LinAlgError:
                pass
    return out


def least_squares6(A: FloatArray, b: FloatArray) -> FloatArray:
    """x (k, 6) minimising |A^T x - b| for A (k, 6, m), b (k, m), by the normal equations."""
    return solve6(A @ np.swapaxes(A, 1, 2), np.einsum("kim,km->ki", A, b))


# ----------------------------------------------------------------------------------------------
# Straight cables: the least-squares pose
# ----------------------------------------------------------------------------------------------
def straight_pose(
    robot: Robot,
    L0: FloatArray,
    p: FloatArray | None = None,
    R: FloatArray | None = None,
    *,
    rtol: float = 1e-13,
    one_sided: bool = False,
) -> tuple[FloatArray, FloatArray, np.ndarray, FloatArray]:
    """Least-squares pose of |A_i - p - R b_i| = L0_i by Gauss-Newton (steps that raise the sum
    of squares are halved), from (p, R) or from the trilateration of A_i - b_i at R = I.

    ``one_sided``: only chords longer than L0 count (what inextensible cables cannot span).
    Returns p (k, 3), R (k, 3, 3), converged (k,) (the last step below ``rtol`` of the robot's
    size) and the sum of squares (k,) at the end.
    """
    platform = robot.platform
    assert platform is not None
    k = L0.shape[0]
    if p is None:
        shifted = robot.with_changes(anchors=robot.anchors - platform.attachments, platform=None)
        p = trilateration(shifted, L0)
    p = np.array(p, dtype=np.float64)
    R = np.broadcast_to(np.eye(3), (k, 3, 3)).copy() if R is None else np.array(R)
    size = 1.0 + float(np.max(np.abs(robot.anchors)))
    tolerance = rtol * size
    done = np.zeros(k, dtype=bool)
    cost = np.full(k, np.inf)
    step = np.zeros((k, 6))
    for _ in range(STRAIGHT_MAX_ITER):
        active = np.flatnonzero(~done)
        if active.size == 0:
            break
        f = frame(robot, p[active], R[active])
        residual = f.chord - L0[active]
        if one_sided:
            residual = np.maximum(residual, 0.0)
        new_cost = np.sum(residual * residual, axis=1)
        worse = new_cost > cost[active] * (1.0 + 1e-12) + 1e-300
        if np.any(worse):  # back half-way along the last step, and look again
            back = active[worse]
            step[back] *= 0.5
            p[back] -= step[back, :3]
            R[back] = turn(R[back], -step[back, 3:])
            done[back] = _length(step[back], size) <= tolerance
            keep = ~worse
            active, residual, new_cost = active[keep], residual[keep], new_cost[keep]
            f = _take(f, keep)
        cost[active] = new_cost
        A = f.wrench_matrix()
        # chord_i changes by -w_i . dq: Gauss-Newton solves A^T dq = residual
        if one_sided:  # fewer than six chords may be too long: the least-norm step
            A = A * (residual > 0)[:, None, :]
            move = np.einsum("kim,km->ki", np.linalg.pinv(np.swapaxes(A, 1, 2)), residual)
        else:
            move = least_squares6(A, residual)
        move = np.where(np.isfinite(move), move, 0.0)
        step[active] = move
        p[active] += move[:, :3]
        R[active] = turn(R[active], move[:, 3:])
        done[active] = _length(move, size) <= tolerance
    return p, R, done, cost


def _length(step: FloatArray, size: float) -> FloatArray:
    """A pose step's size in metres: the move of p, or of a point at the robot's size."""
    return np.maximum(
        np.linalg.norm(step[:, :3], axis=1), size * np.linalg.norm(step[:, 3:], axis=1)
    )


def _take(f: Frame, rows: np.ndarray) -> Frame:
    return Frame(*(getattr(f, name)[rows] for name in Frame.__dataclass_fields__))


# ----------------------------------------------------------------------------------------------
# The start of the sagging solve
# ----------------------------------------------------------------------------------------------
def _parabolic_sag(
    t: FloatArray, bending: FloatArray, stretch: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Sag L0 - chord of a shallow cable at chord tension t, and its derivative in t."""
    return bending / (t * t) - stretch * t, -2.0 * bending / (t * t * t) - stretch


def compatible_tensions(
    A: FloatArray, wrench: FloatArray, residual: FloatArray, f: Frame, cables: Cables
) -> FloatArray:
    """Straight tensions t (k, m) with A t = -wrench whose sags the lengths can take.

    The lengths satisfy A^T dq = residual + sag(t) for some pose step dq only when N^T (residual
    + sag(t)) = 0, N spanning the null space of A (m - 6 columns). With t = t_p + N lam, that is
    m - 6 equations in lam whose Jacobian N^T diag(sag') N is negative definite (sag falls with
    tension): Newton, halved to keep every t positive, with the sag of a shallow cable. Rows
    where it fails keep the least-norm tensions t_p (floored later).
    """
    k, _, m = A.shape
    gram = A @ np.swapaxes(A, 1, 2)
    y = solve6(gram, -wrench)
    t_p = np.einsum("kim,ki->km", A, y)
    if m == 6:
        return t_p
    _, _, vt = np.linalg.svd(np.where(np.isfinite(A), A, 0.0), full_matrices=True)
    N = np.swapaxes(vt[:, 6:, :], 1, 2)  # (k, m, m - 6)
    bending = (cables.w * f.d) ** 2 * f.chord / 24.0
    stretch = f.chord * cables.inv_ea
    lam = np.zeros((k, m - 6))
    t = t_p.copy()
    positive = np.all(t > 0, axis=1)
    rows = np.flatnonzero(~positive)
    if rows.size:
        lam[rows] = _inside(t_p[rows], N[rows])
        t[rows] = t_p[rows] + np.einsum("kmj,kj->km", N[rows], lam[rows])
        positive[rows] = np.all(t[rows] > 0, axis=1)
    solved = np.zeros(k, dtype=bool)
    for _ in range(COMPATIBLE_MAX_ITER):
        rows = np.flatnonzero(positive & ~solved)
        if rows.size == 0:
            break
        sag, slope = _parabolic_sag(t[rows], bending[rows], stretch[rows])
        Nr = N[rows]
        gap = np.einsum("kmj,km->kj", Nr, residual[rows] + sag)
        jac = np.einsum("kmi,km,kmj->kij", Nr, slope, Nr)
        try:
            step = -np.linalg.solve(jac, gap[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break
        scale = np.ones(rows.size)
        trial = t_p[rows] + np.einsum("kmj,kj->km", Nr, lam[rows] + step)
        for _ in range(COMPATIBLE_HALVINGS):
            bad = ~np.all(trial > 0, axis=1)
            if not np.any(bad):
                break
            scale[bad] *= 0.5
            trial[bad] = t_p[rows[bad]] + np.einsum(
                "kmj,kj->km", Nr[bad], lam[rows[bad]] + scale[bad, None] * step[bad]
            )
        good = np.all(trial > 0, axis=1) & np.all(np.isfinite(trial), axis=1)
        lam[rows[good]] += scale[good, None] * step[good]
        t[rows[good]] = trial[good]
        size = np.abs(scale[:, None] * step).max(axis=1)
        solved[rows[~good | (size <= 1e-10 * (1.0 + np.abs(t[rows]).max(axis=1)))]] = True
    return np.where(np.isfinite(t) & positive[:, None], t, t_p)


def _inside(t_p: FloatArray, N: FloatArray) -> FloatArray:
    """lam (k, r) with t_p + N lam > 0 where the tensions can all be positive: the mean of the
    vertices of the polytope {lam : t_p + N lam >= 0} (each where r tensions are zero), which
    lies inside it; NaN where it has no vertex."""
    k, m, r = N.shape
    total = np.zeros((k, r))
    count = np.zeros(k)
    for subset in itertools.combinations(range(m), r):
        chosen = list(subset)
        block = N[:, chosen, :]
        solvable = np.abs(np.linalg.det(block)) > 1e-12
        vertex = np.zeros((k, r))
        if np.any(solvable):
            vertex[solvable] = np.linalg.solve(block[solvable], -t_p[solvable][:, chosen, None])[
                ..., 0
            ]
        tension = t_p + np.einsum("kmj,kj->km", N, vertex)
        scale = 1e-9 * (1.0 + np.abs(t_p).max(axis=1))
        feasible = solvable & np.all(tension >= -scale[:, None], axis=1)
        total[feasible] += vertex[feasible]
        count[feasible] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / count[:, None]


def first_order_start(
    robot: Robot, cables: Cables, p: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(p, R, H, V) for the first Newton step, from the equilibrium linearised about (p, R).

    Straight tensions t balance the load (compatible with the lengths' redundancy, see
    :func:`compatible_tensions`); with the sag s_i(t_i) that tension gives each cable, the pose
    step dq solves A^T dq = chord - L0 + s (least squares); H follows from t, and V from the
    inextensible catenary with that H through the new B_i.
    """
    m = cables.L0.shape[1]
    f = frame(robot, p, R)
    A = f.wrench_matrix()
    residual = f.chord - cables.L0
    t = compatible_tensions(A, load(robot, f), residual, f, cables)
    floor = 0.1 * (np.linalg.norm(robot.wrench) + np.sum(cables.w * cables.L0, axis=1)) / m
    t = np.where(np.isfinite(t), np.maximum(t, floor[:, None]), floor[:, None])
    H = t * f.d / f.chord
    _, length = catenary.inextensible_given_horizontal(
        H, np.where(f.d > 0, f.d, 1e-300), f.dz, cables.w
    )
    sag = length / (1.0 + t * cables.inv_ea) - f.chord
    step = least_squares6(A, residual + np.where(np.isfinite(sag), sag, 0.0))
    step = np.where(np.isfinite(step), step, 0.0)
    step *= limit_ratio(step, f, np.ones(p.shape[0]))[:, None]
    p = p + step[:, :3]
    R = turn(R, step[:, 3:])
    f = frame(robot, p, R)
    H = t * f.d / f.chord
    V, _ = catenary.inextensible_given_horizontal(H, np.where(f.d > 0, f.d, 1.0), f.dz, cables.w)
    V = np.where(np.isfinite(V), V, t * f.dz / f.chord + cables.w * cables.L0)
    return p, R, H, V


def limit_ratio(step: FloatArray, f: Frame, ratio: FloatArray, fraction: float = 1.0) -> FloatArray:
    """The ratio (k,) shortened so that no attachment point moves by more than ``fraction`` x
    MAX_MOVE of the shortest chord and the platform turns by at most ``fraction`` x MAX_TURN."""
    move = np.sqrt(np.max(np.sum(moves(f, step) ** 2, axis=2), axis=1))
    limit = fraction * MAX_MOVE * np.min(f.chord, axis=1)
    angle = np.linalg.norm(step[:, 3:], axis=1)
    turn_limit = fraction * MAX_TURN
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.minimum(ratio, np.where(move > limit, limit / move, 1.0))
        return np.minimum(ratio, np.where(angle > turn_limit, turn_limit / angle, 1.0))


# ----------------------------------------------------------------------------------------------
# Newton on the whole system
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Linearised:
    """The system at (p, R, H, V): residuals, the Newton step's pieces and the stiffness."""

    frame: Frame
    span_residual: FloatArray  # (k, m), m
    rise_residual: FloatArray
    effector_force: FloatArray  # (k, m) V - w L0, N
    flex_inverse: tuple[FloatArray, FloatArray, FloatArray]  # J_i^-1: hh, hv, vv
    wrench: FloatArray  # (k, 6) net force and moment on the platform
    stiffness: FloatArray  # (k, 6, 6)


def linearise(
    robot: Robot, cables: Cables, p: FloatArray, R: FloatArray, H: FloatArray, V: FloatArray
) -> Linearised:
    f = frame(robot, p, R)
    closure = catenary.closure_given_length(H, V, cables.L0, f.d, f.dz, cables.w, cables.inv_ea)
    inv_det = 1.0 / (closure.span_by_h * closure.rise_by_v - closure.span_by_v**2)
    k_hh = closure.rise_by_v * inv_det
    k_hv = -closure.span_by_v * inv_det
    k_vv = closure.span_by_h * inv_det
    forces = np.stack([H * f.ex, H * f.ey, closure.effector_force], axis=-1)
    # K_i = C_i^T J_i^-1 C_i + (H_i / d_i)(I - e_i e_i^T) on the horizontal block
    geometric = H / np.where(f.d > 0, f.d, np.inf)
    radial = k_hh - geometric
    K = np.empty((*H.shape, 3, 3))
    K[..., 0, 0] = geometric + radial * f.ex * f.ex
    K[..., 0, 1] = K[..., 1, 0] = radial * f.ex * f.ey
    K[..., 1, 1] = geometric + radial * f.ey * f.ey
    K[..., 0, 2] = K[..., 2, 0] = k_hv * f.ex
    K[..., 1, 2] = K[..., 2, 1] = k_hv * f.ey
    K[..., 2, 2] = k_vv
    r, S = pose_system(robot, f, forces, K)
    return Linearised(
        f,
        closure.span_residual,
        closure.rise_residual,
        closure.effector_force,
        (k_hh, k_hv, k_vv),
        r,
        S,
    )


def newton_step(lin: Linearised) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The Newton step (dq (k, 6), dH, dV (k, m)) from the 6 x 6 Schur system on the pose."""
    f = lin.frame
    k_hh, k_hv, k_vv = lin.flex_inverse
    g1, g2 = lin.span_residual, lin.rise_residual
    a = k_hh * g1 + k_hv * g2
    b = k_hv * g1 + k_vv * g2
    step = solve6(lin.stiffness, lin.wrench - lift(f, np.stack([f.ex * a, f.ey * a, b], axis=-1)))
    moved = moves(f, step)
    r1 = g1 + f.ex * moved[..., 0] + f.ey * moved[..., 1]
    r2 = g2 + moved[..., 2]
    return step, -(k_hh * r1 + k_hv * r2), -(k_hv * r1 + k_vv * r2)


def floors(lin: Linearised, p: FloatArray, robot: Robot) -> FloatArray:
    """The smallest net force and moment (k, 2) resolvable at the pose: the stiffness times the
    rounding of a position (eps of the robot's size) and of a rotation (eps)."""
    S = np.abs(lin.stiffness)
    size = 1.0 + np.abs(p).max(axis=1) + float(np.abs(robot.anchors).max())
    rows = size[:, None] * S[:, :, :3].sum(axis=2) + S[:, :, 3:].sum(axis=2)
    eps = 8.0 * np.finfo(float).eps
    return eps * np.stack([rows[:, :3].max(axis=1), rows[:, 3:].max(axis=1)], axis=1)


@dataclass(frozen=True)
class NewtonResult:
    """Where :func:`catenary_newton` ends, and for converged rows the system's evaluation there
    (NaN elsewhere)."""

    p: FloatArray  # (k, 3)
    R: FloatArray  # (k, 3, 3)
    H: FloatArray  # (k, m)
    V: FloatArray
    converged: np.ndarray  # (k,)
    span_residual: FloatArray  # (k, m)
    rise_residual: FloatArray
    effector_force: FloatArray
    wrench: FloatArray  # (k, 6)
    floor: FloatArray  # (k, 2) force, moment


def catenary_newton(
    robot: Robot,
    cables: Cables,
    p: FloatArray,
    R: FloatArray,
    H: FloatArray,
    V: FloatArray,
    *,
    max_iter: int = NEWTON_MAX_ITER,
    shorten: float = 1.0,
) -> NewtonResult:
    """Newton on the 6 + 2m equations. Steps keep every H positive (and below ten times itself)
    and move no attachment point by more than ``shorten`` x MAX_MOVE of the shortest chord.
    Converged: every cable closes and the force and moment are at rounding level (relative, or
    :func:`floors`); then one more (polishing) step, evaluated once more for the answer."""
    p, R, H, V = p.copy(), R.copy(), H.copy(), V.copy()
    k, m = H.shape
    converged = np.zeros(k, dtype=bool)
    final = {name: np.full((k, m), np.nan) for name in ("span", "rise", "effector")}
    final_wrench = np.full((k, 6), np.nan)
    final_floor = np.full((k, 2), np.nan)
    platform = robot.platform
    assert platform is not None
    reach = 1.0 + float(
        np.linalg.norm(platform.attachments, axis=1).max() + np.linalg.norm(platform.center_of_mass)
    )
    load_size = 1.0 + float(np.linalg.norm(robot.wrench))
    polishing = np.zeros(k, dtype=bool)
    running = np.ones(k, dtype=bool)
    for _ in range(max_iter + 1):
        checkpoint()
        rows = np.flatnonzero(running)
        if rows.size == 0:
            break
        Hw, Vw = H[rows], V[rows]
        lin = linearise(robot, cables.take(rows), p[rows], R[rows], Hw, Vw)
        closure = np.maximum(np.abs(lin.span_residual), np.abs(lin.rise_residual))
        closes = np.all(closure <= CLOSURE_RTOL * (1.0 + lin.frame.chord), axis=1)
        scale = FORCE_RTOL * (load_size + np.sum(np.hypot(Hw, Vw), axis=1))
        force = np.abs(lin.wrench[:, :3]).max(axis=1)
        moment = np.abs(lin.wrench[:, 3:]).max(axis=1)
        floor = floors(lin, p[rows], robot)
        close = (
            closes
            & (force <= np.maximum(scale, floor[:, 0]))
            & (moment <= np.maximum(scale * reach, floor[:, 1]))
        )
        finished = polishing[rows]
        done = rows[finished]
        converged[done] = True
        final["span"][done] = lin.span_residual[finished]
        final["rise"][done] = lin.rise_residual[finished]
        final["effector"][done] = lin.effector_force[finished]
        final_wrench[done] = lin.wrench[finished]
        final_floor[done] = floor[finished]
        blown = ~(np.all(np.isfinite(lin.wrench), axis=1) & np.all(Hw > 0, axis=1))
        polishing[rows] |= close
        step, step_h, step_v = newton_step(lin)
        with np.errstate(divide="ignore", invalid="ignore"):
            shrink = np.min(
                np.where(
                    step_h < -0.9 * Hw,
                    -0.9 * Hw / step_h,
                    np.where(step_h > 9.0 * Hw, 9.0 * Hw / step_h, 1.0),
                ),
                axis=1,
            )
        ratio = limit_ratio(step, lin.frame, shrink, shorten)
        good = (
            np.isfinite(ratio)
            & np.all(np.isfinite(step), axis=1)
            & np.all(np.isfinite(step_h), axis=1)
            & np.all(np.isfinite(step_v), axis=1)
        )
        stop = finished | blown | ~good
        go = ~stop
        moving = rows[go]
        ratio = ratio[go, None]
        p[moving] += ratio * step[go, :3]
        R[moving] = turn(R[moving], ratio * step[go, 3:])
        H[moving] += ratio * step_h[go]
        V[moving] += ratio * step_v[go]
        running[rows[stop]] = False
    return NewtonResult(
        p,
        R,
        H,
        V,
        converged,
        final["span"],
        final["rise"],
        final["effector"],
        final_wrench,
        final_floor,
    )
