"""Slow, per-pose reference implementations that the vectorised core is checked against.

Nothing here imports the core's numerics (only ``cdpr.robot`` for the configuration): every
quantity is recomputed from docs/physics.md with general-purpose scipy solvers or exhaustive
enumeration, one pose (or one cable) at a time.

Tension distribution (straight model)
    * status and feasibility margin: one HiGHS LP per pose (``linprog(method="highs")``) that
      maximises the smallest slack to the tension bounds;
    * ``lp``: HiGHS for the optimal value, and an exact active-set enumeration (all 3^m ways of
      fixing each cable at its lower bound, its upper bound or leaving it free) for the optimal set
      and its least-norm point (the tie-break of docs/physics.md);
    * ``min_norm``: the same exact enumeration (the QP optimum is the least-norm point of the
      affine set of its own active set, so the least-norm feasible candidate is the optimum);
    * ``closed_form``: Pott's improved closed form, written as a plain loop.

Catenary: ``scipy.optimize.fsolve`` on the two Irvine equations with a complex-step Jacobian
(exact to rounding, and independent of any hand-derived Jacobian in the core).

Coupled statics: SLSQP over (H_i, V_i, L0_i) with the Irvine equations and the equilibrium of P
as equality constraints and the catenary tension limits as inequalities.

Forward kinematics: ``fsolve`` on the 3 + 2m equations in (P, H_i, V_i) with a complex-step
Jacobian; the effector's stiffness by central differences of the fsolve catenaries' forces;
straight cables by ``least_squares`` (inextensible) and ``fsolve`` on the force (elastic).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, fsolve, least_squares, linprog, minimize, minimize_scalar

from cdpr.robot import Robot

FloatArray = NDArray[np.float64]

# A pose whose structure matrix has a smallest singular value below this is singular ("invalid").
SINGULAR_SIGMA = 1e-10
# Between SINGULAR_SIGMA and this the singular/regular decision is ambiguous: poses are skipped.
AMBIGUOUS_SIGMA = 1e-6
# A pose whose LP feasibility margin (largest uniform slack to the bounds) is within
# FEASIBILITY_MARGIN_REL * (1 + tau_max) of zero is too close to the wrench-feasible boundary
# for the ok/infeasible decision to be well posed: such poses are skipped.
FEASIBILITY_MARGIN_REL = 1e-6
# The coupled reference only looks for solutions whose cables are at most this many chords long.
MAX_LENGTH_PER_CHORD = 1.5


# ----------------------------------------------------------------------------------------------
# Geometry
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PoseGeometry:
    """Straight-line geometry of one pose (docs/physics.md, seed eq. 1-4)."""

    vectors: FloatArray  # (m, 3) A_i - P
    chord: FloatArray  # (m,)
    structure: FloatArray  # (3, m) U = [u_1 ... u_m]
    horizontal_distance: FloatArray  # (m,) d_i
    height: FloatArray  # (m,) h_i = z_A - z_P
    horizontal_unit: FloatArray  # (m, 3) toward the anchor, zero where d = 0
    sigma_min: float  # smallest singular value of U


def pose_geometry(robot: Robot, pose: FloatArray) -> PoseGeometry:
    anchors = np.asarray(robot.anchors, dtype=float)
    vectors = anchors - np.asarray(pose, dtype=float)[None, :]
    chord = np.array([math.sqrt(float(v @ v)) for v in vectors])
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = vectors / chord[:, None]
    d = np.hypot(vectors[:, 0], vectors[:, 1])
    e = np.zeros_like(vectors)
    for i in range(len(d)):
        if d[i] > 0:
            e[i, :2] = vectors[i, :2] / d[i]
    if np.all(np.isfinite(unit)):
        sigma = float(np.linalg.svd(unit.T, compute_uv=False)[-1])
    else:
        sigma = 0.0
    return PoseGeometry(vectors, chord, unit.T, d, vectors[:, 2], e, sigma)


def classify_pose(robot: Robot, pose: FloatArray) -> tuple[str | None, bool]:
    """(``"invalid"`` or None, ambiguous) from the pose alone, before any tension is computed."""
    pose = np.asarray(pose, dtype=float)
    if not np.all(np.isfinite(pose)):
        return "invalid", False
    geometry = pose_geometry(robot, pose)
    if np.min(geometry.chord) == 0.0:
        return "invalid", False
    if np.min(geometry.chord) < 1e-9:
        return None, True
    if geometry.sigma_min < SINGULAR_SIGMA:
        return "invalid", False
    if geometry.sigma_min < AMBIGUOUS_SIGMA:
        return None, True
    return None, False


# ----------------------------------------------------------------------------------------------
# Tension distribution, straight model
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TensionReference:
    status: str  # "ok" | "infeasible" | "invalid"
    tensions: FloatArray  # (m,), NaN unless ok
    ambiguous: bool = False  # the pose is within a documented margin of a decision boundary
    objective: float = math.nan  # the method's objective at the optimum
    unique: bool = True  # lp: the optimal set is a single point
    tie_ambiguous: bool = False  # lp: a vertex is optimal to within 1e-6 but not to 1e-9
    details: dict[str, float] = field(default_factory=dict)


def feasibility_margin(structure: FloatArray, wrench: FloatArray, lo: float, hi: float) -> float:
    """Largest t with U tau = -W and lo + t <= tau_i <= hi - t (HiGHS); -inf if none."""
    m = structure.shape[1]
    # variables (tau_1..tau_m, t); maximise t
    cost = np.zeros(m + 1)
    cost[-1] = -1.0
    a_eq = np.hstack([structure, np.zeros((3, 1))])
    eye = np.eye(m)
    a_ub = np.vstack([np.hstack([-eye, np.ones((m, 1))]), np.hstack([eye, np.ones((m, 1))])])
    b_ub = np.concatenate([-np.full(m, lo), np.full(m, hi)])
    bounds = [(None, None)] * m + [(None, (hi - lo) / 2)]
    result = linprog(
        cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=-wrench, bounds=bounds, method="highs"
    )
    if result.status == 2:
        return -math.inf
    if result.status != 0:
        raise RuntimeError(f"reference LP failed: {result.message}")
    return float(result.x[-1])


def highs_least_sum(
    structure: FloatArray, wrench: FloatArray, lo: float, hi: float
) -> tuple[int, float]:
    """HiGHS on the paper's LP: (scipy status, optimal value)."""
    m = structure.shape[1]
    result = linprog(
        np.ones(m), A_eq=structure, b_eq=-wrench, bounds=[(lo, hi)] * m, method="highs"
    )
    return int(result.status), float(result.fun) if result.status == 0 else math.nan


@cache
def _codes(m: int) -> np.ndarray:
    """(3^m, m) active-set codes: 0 free, 1 at the lower bound, 2 at the upper bound."""
    return np.array(list(itertools.product((0, 1, 2), repeat=m)), dtype=np.int8)


@dataclass(frozen=True)
class _Candidates:
    tensions: FloatArray  # (K, m)
    feasible: np.ndarray  # (K,) bool
    objective_constant: np.ndarray  # (K,) bool: sum(tau) is constant on the candidate's face


def _enumerate(structure: FloatArray, wrench: FloatArray, lo: float, hi: float) -> _Candidates:
    """For every active set, the least-norm point of {U tau = -W, fixed cables at their bound}."""
    m = structure.shape[1]
    codes = _codes(m)
    free = codes == 0
    fixed = np.where(codes == 1, lo, np.where(codes == 2, hi, 0.0))
    rhs = -wrench[None, :] - fixed @ structure.T  # (K, 3)
    a_free = structure[None, :, :] * free[:, None, :]  # (K, 3, m), fixed columns zeroed
    pinv = np.linalg.pinv(a_free)  # (K, m, 3); rows of fixed cables are zero
    tensions = fixed + np.einsum("kmr,kr->km", pinv, rhs)
    scale = 1.0 + hi
    equality = np.abs(tensions @ structure.T + wrench[None, :]).max(axis=1)
    tol = 1e-9 * scale
    feasible = (
        (equality <= 1e-9 * (1.0 + np.linalg.norm(wrench)))
        & np.all(tensions >= lo - tol, axis=1)
        & np.all(tensions <= hi + tol, axis=1)
    )
    # sum(tau) is constant on the face iff the free part of 1 is orthogonal to null(U_free)
    null_projector = np.eye(m)[None] - pinv @ a_free
    ones_free = free.astype(float)
    drift = np.linalg.norm(np.einsum("kij,kj->ki", null_projector, ones_free), axis=1)
    return _Candidates(tensions, feasible, drift <= 1e-9)


def _straight_problem(robot: Robot, pose: FloatArray):
    geometry = pose_geometry(robot, pose)
    lo, hi = (float(v) for v in robot.tension_limits)
    return geometry, np.asarray(robot.wrench, dtype=float), lo, hi


def _status_or_none(robot: Robot, pose: FloatArray, m: int):
    invalid, ambiguous = classify_pose(robot, pose)
    nan = np.full(m, np.nan)
    if invalid is not None:
        return TensionReference("invalid", nan, ambiguous=False)
    if ambiguous:
        return TensionReference("invalid", nan, ambiguous=True)
    return None


def reference_tension(robot: Robot, pose: FloatArray, method: str) -> TensionReference:
    """The reference answer of ``distribute`` for one pose."""
    m = robot.n_cables
    early = _status_or_none(robot, pose, m)
    if early is not None:
        return early
    geometry, wrench, lo, hi = _straight_problem(robot, pose)
    structure = geometry.structure
    if method == "closed_form":
        return _closed_form(structure, wrench, lo, hi)
    margin = feasibility_margin(structure, wrench, lo, hi)
    ambiguous = abs(margin) <= FEASIBILITY_MARGIN_REL * (1.0 + hi)
    nan = np.full(m, np.nan)
    if margin < 0:
        return TensionReference("infeasible", nan, ambiguous=ambiguous, details={"margin": margin})
    candidates = _enumerate(structure, wrench, lo, hi)
    if not np.any(candidates.feasible):
        if ambiguous:
            return TensionReference("ok", nan, ambiguous=True, details={"margin": margin})
        raise RuntimeError("reference: LP says feasible but no feasible vertex was enumerated")
    if method == "min_norm":
        tensions = candidates.tensions[candidates.feasible]
        norms = np.linalg.norm(tensions, axis=1)
        best = tensions[np.argmin(norms)]
        return TensionReference(
            "ok",
            best,
            ambiguous=ambiguous,
            objective=float(norms.min()),
            details={"margin": margin},
        )
    if method == "lp":
        keep = candidates.feasible & candidates.objective_constant
        tensions = candidates.tensions[keep]
        sums = tensions.sum(axis=1)
        best_sum = float(sums.min())
        scale = 1.0 + abs(best_sum)
        optimal = sums <= best_sum + 1e-9 * scale
        near = (sums > best_sum + 1e-9 * scale) & (sums <= best_sum + 1e-6 * scale)
        optimal_tensions = tensions[optimal]
        norms = np.linalg.norm(optimal_tensions, axis=1)
        best = optimal_tensions[np.argmin(norms)]
        spread = float(np.max(np.abs(optimal_tensions - best[None, :])))
        highs_status, highs_value = highs_least_sum(structure, wrench, lo, hi)
        return TensionReference(
            "ok",
            best,
            ambiguous=ambiguous,
            objective=best_sum,
            unique=spread <= 1e-9 * (1.0 + hi),
            tie_ambiguous=bool(np.any(near)),
            details={
                "margin": margin,
                "highs_status": highs_status,
                "highs_value": highs_value,
                "optimal_spread": spread,
            },
        )
    raise ValueError(f"unknown method {method!r}")


def _closed_form(
    structure: FloatArray, wrench: FloatArray, lo: float, hi: float
) -> TensionReference:
    """Pott's improved closed form: fix the worst violator at its bound, solve the rest again."""
    m = structure.shape[1]
    mean = (lo + hi) / 2.0
    delta = FEASIBILITY_MARGIN_REL * (1.0 + hi)
    tensions = np.full(m, np.nan)
    free = list(range(m))
    fixed: dict[int, float] = {}
    ambiguous = False
    while True:
        if len(free) < 3:
            return TensionReference("infeasible", np.full(m, np.nan), ambiguous=ambiguous)
        u_free = structure[:, free]
        if np.linalg.svd(u_free, compute_uv=False)[-1] < AMBIGUOUS_SIGMA:
            # the remaining cables cannot balance an arbitrary wrench: the algorithm is ill posed
            return TensionReference("infeasible", np.full(m, np.nan), ambiguous=True)
        load = wrench.copy()
        for i, value in fixed.items():
            load += structure[:, i] * value
        tau_mean = np.full(len(free), mean)
        tau_free = tau_mean - np.linalg.pinv(u_free) @ (load + u_free @ tau_mean)
        violation = np.maximum(lo - tau_free, tau_free - hi)
        order = np.argsort(-violation)
        worst = violation[order[0]]
        if abs(worst) <= delta:
            ambiguous = True  # a cable sits on its bound: fixing it or not is a rounding decision
        if len(order) > 1 and worst > 0 and violation[order[1]] > worst - delta:
            ambiguous = True  # two cables violate equally: which one is fixed is not defined
        if worst <= 0:
            for k, i in enumerate(free):
                tensions[i] = tau_free[k]
            for i, value in fixed.items():
                tensions[i] = value
            objective = float(np.linalg.norm(tensions - mean))
            return TensionReference("ok", tensions, ambiguous=ambiguous, objective=objective)
        j = free[order[0]]
        fixed[j] = lo if tau_free[order[0]] < lo else hi
        free.remove(j)


def straight_residual(robot: Robot, pose: FloatArray, tensions: FloatArray) -> float:
    geometry = pose_geometry(robot, pose)
    return float(np.linalg.norm(geometry.structure @ tensions + robot.wrench))


# ----------------------------------------------------------------------------------------------
# Catenary (Irvine), one cable
# ----------------------------------------------------------------------------------------------
def irvine_span(
    horizontal: complex, vertical: complex, length: complex, w: float, inv_ea: float
) -> tuple[complex, complex]:
    """(d, h) of the anchor relative to P for the given end forces and unstrained length."""
    # numpy's complex functions, so that a complex step differentiates them exactly
    lower = vertical - w * length
    d = horizontal * length * inv_ea + (horizontal / w) * (
        np.arcsinh(vertical / horizontal) - np.arcsinh(lower / horizontal)
    )
    h = (vertical * length - w * length**2 / 2) * inv_ea + (1.0 / w) * (
        np.sqrt(horizontal**2 + vertical**2) - np.sqrt(horizontal**2 + lower**2)
    )
    return d, h


def irvine_magnitude(
    horizontal: float, vertical: float, length: float, w: float, inv_ea: float
) -> float:
    """Size of the terms summed in ``irvine_span``: their rounding sets the attainable residual."""
    lower = vertical - w * length
    terms = (
        abs(horizontal / w)
        * (1 + abs(math.asinh(vertical / horizontal)) + abs(math.asinh(lower / horizontal)))
        + (math.hypot(horizontal, vertical) + math.hypot(horizontal, lower)) / w
        + (abs(horizontal) + abs(vertical) + w * length) * length * inv_ea
    )
    return float(terms)


def _complex_step_jacobian(func, x: FloatArray) -> FloatArray:
    step = 1e-30
    columns = []
    for j in range(len(x)):
        shifted = x.astype(complex)
        shifted[j] += 1j * step
        columns.append(np.imag(np.asarray(func(shifted))) / step)
    return np.array(columns).T


def catenary_from_horizontal(
    horizontal: float, d: float, h: float, w: float, inv_ea: float
) -> tuple[float, float]:
    """(V, L0) through fsolve on the Irvine equations; w = 0 is the straight cable."""
    vertical, length, _, _ = catenary_from_horizontal_with_error(horizontal, d, h, w, inv_ea)
    return vertical, length


def catenary_from_horizontal_with_error(
    horizontal: float, d: float, h: float, w: float, inv_ea: float
) -> tuple[float, float, float, float]:
    """(V, L0, error bound of V, error bound of L0).

    The bounds are the attainable residual (rounding of the Irvine terms) mapped through the
    inverse Jacobian: what the reference itself can guarantee. For a taut, nearly vertical cable
    V is much less well determined than L0.
    """
    chord = math.hypot(d, h)
    if w == 0.0:
        tension = horizontal * chord / d  # zero tension is fine: a straight, unstrained cable
        return horizontal * h / d, chord / (1.0 + tension * inv_ea), 0.0, 0.0

    def residual(x):
        span_d, span_h = irvine_span(horizontal, x[0], x[1], w, inv_ea)
        return [span_d - d, span_h - h]

    # start from the textbook inextensible length L0^2 = h^2 + (2a sinh(d/2a))^2, a = H/w, and
    # the V that satisfies the height equation for it (a monotone 1-D problem); fsolve then
    # solves both Irvine equations, stretch included
    a = horizontal / w
    if d / a > 200:
        # sinh(100): a cable kilometres long hanging between points metres apart; the reference
        # does not go there and the tests skip such cables
        raise ValueError(f"reference catenary too slack: w d / H = {d / a!r}")
    length_guess = math.hypot(h, 2 * a * math.sinh(d / (2 * a)))

    def height_gap(vertical: float) -> float:
        lower = vertical - w * length_guess
        return (math.hypot(horizontal, vertical) - math.hypot(horizontal, lower)) / w - h

    v_low, v_high = -1.0, w * length_guess + 1.0
    while height_gap(v_low) > 0:
        v_low *= 2
    while height_gap(v_high) < 0:
        v_high *= 2
    vertical_guess = brentq(
        height_gap, v_low, v_high, xtol=1e-13 * (1 + w * length_guess), rtol=1e-15, maxiter=500
    )
    guesses = [np.array([vertical_guess, length_guess])]
    tension_guess = horizontal * chord / d
    guesses.append(
        np.array([horizontal * h / d + w * chord / 2, chord / (1.0 + tension_guess * inv_ea)])
    )
    try:
        return _solve(
            residual,
            guesses,
            scale=chord,
            magnitude=lambda x: irvine_magnitude(horizontal, x[0], x[1], w, inv_ea),
        )
    except RuntimeError as error:
        raise RuntimeError(
            f"{error}: H={horizontal!r} d={d!r} h={h!r} w={w!r} inv_ea={inv_ea!r}"
        ) from None


def _log_sinh(x: float) -> float:
    if x < 20:
        return math.log(math.sinh(x))
    return x + math.log1p(-math.exp(-2 * x)) - math.log(2.0)


def catenary_from_length(
    length: float, d: float, h: float, w: float, inv_ea: float
) -> tuple[float, float]:
    """(H, V) for a given unstrained length (see ``catenary_from_length_with_error``)."""
    horizontal, vertical, _, _ = catenary_from_length_with_error(length, d, h, w, inv_ea)
    return horizontal, vertical


def catenary_from_length_with_error(
    length: float, d: float, h: float, w: float, inv_ea: float
) -> tuple[float, float, float, float]:
    """(H, V, error bound of H, error bound of V) for a given unstrained length.

    Start: the textbook inextensible catenary of that length, sqrt(L^2 - h^2) = 2a sinh(d/2a)
    solved for a = H/w in log space (monotone), and V from the height equation; for a cable
    shorter than its chord (stretched) a straight-cable guess. fsolve then solves both Irvine
    equations with the stretch.
    """

    def residual(x):
        span_d, span_h = irvine_span(x[0], x[1], length, w, inv_ea)
        return [span_d - d, span_h - h]

    chord = math.hypot(d, h)
    guesses = []
    if length > chord:
        target = 0.5 * math.log(length**2 - h**2)

        def gap(log_a: float) -> float:
            a = math.exp(log_a)
            return math.log(2 * a) + _log_sinh(d / (2 * a)) - target

        log_a = brentq(gap, math.log(d) - 60, math.log(d) + 60, xtol=1e-15, rtol=1e-15)
        horizontal = w * math.exp(log_a)

        def height_gap(vertical: float) -> float:
            lower = vertical - w * length
            return (math.hypot(horizontal, vertical) - math.hypot(horizontal, lower)) / w - h

        v_low, v_high = -1.0, w * length + 1.0
        while height_gap(v_low) > 0:
            v_low *= 2
        while height_gap(v_high) < 0:
            v_high *= 2
        vertical = brentq(
            height_gap, v_low, v_high, xtol=1e-13 * (1 + w * length), rtol=1e-15, maxiter=500
        )
        guesses.append(np.array([horizontal, vertical]))
    if inv_ea > 0:
        tension = max(chord / length - 1, 1e-9) / inv_ea
        guesses.append(np.array([tension * d / chord, tension * h / chord + w * length / 2]))
    if not guesses:
        raise ValueError("an inextensible cable shorter than its chord cannot span it")

    def magnitude(x):
        return irvine_magnitude(x[0], x[1], length, w, inv_ea)

    return _solve(residual, guesses, scale=chord, positive_first=True, magnitude=magnitude)


def _solve(
    residual, guesses, *, scale: float, magnitude, positive_first: bool = False
) -> tuple[float, float]:
    """fsolve from each guess in turn; accept a root whose residual is at rounding level."""

    def real_residual(x):
        return np.real(np.asarray(residual(x.astype(complex)), dtype=complex))

    def jacobian(x):
        return _complex_step_jacobian(residual, x)

    best = None
    for guess in guesses:
        with np.errstate(all="ignore"):
            x, _info, _ier, _msg = fsolve(
                real_residual, guess, fprime=jacobian, xtol=1e-14, full_output=True
            )
            if positive_first and not x[0] > 0:
                continue
            for _ in range(3):  # Newton polish with the exact (complex-step) Jacobian
                f = real_residual(x)
                if not np.all(np.isfinite(f)):
                    break
                try:
                    x = x - np.linalg.solve(jacobian(x), f)
                except np.linalg.LinAlgError:
                    break
            f = real_residual(x)
        if positive_first and not x[0] > 0:
            continue
        if not np.all(np.isfinite(f)):
            continue
        attainable = 1e-12 * (1.0 + scale) + 64 * np.finfo(float).eps * magnitude(x)
        if np.max(np.abs(f)) <= attainable:
            best = x
            break
    if best is None:
        raise RuntimeError("reference catenary did not converge")
    noise = 8 * np.finfo(float).eps * magnitude(best) + 1e-15 * (1.0 + scale)
    with np.errstate(all="ignore"):
        try:
            error = np.abs(np.linalg.inv(jacobian(best))) @ np.array([noise, noise])
        except np.linalg.LinAlgError:
            error = np.array([np.inf, np.inf])
    return float(best[0]), float(best[1]), float(error[0]), float(error[1])


def catenary_curve(
    horizontal: float, vertical: float, length: float, w: float, inv_ea: float, s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """In-plane (x, z) at unstrained arclength s from P (x toward the anchor, z up)."""
    lower = vertical - w * length  # vertical tension component at P
    vs = lower + w * s
    if w == 0.0:
        tension = math.hypot(horizontal, lower)
        if tension == 0.0:
            raise ValueError("a weightless cable without tension has no defined shape")
        stretch = 1.0 + tension * inv_ea
        return s * stretch * horizontal / tension, s * stretch * lower / tension
    x = horizontal * s * inv_ea + (horizontal / w) * (
        np.arcsinh(vs / horizontal) - np.arcsinh(lower / horizontal)
    )
    z = (lower * s + w * s**2 / 2) * inv_ea + (1.0 / w) * (
        np.sqrt(horizontal**2 + vs**2) - np.sqrt(horizontal**2 + lower**2)
    )
    return x, z


def max_deflection_brute(
    horizontal: float,
    vertical: float,
    length: float,
    d: float,
    h: float,
    w: float,
    inv_ea: float,
    samples: int = 20001,
) -> float:
    """Largest distance curve-chord: dense sampling, then a bounded 1-D refinement."""
    chord = math.hypot(d, h)
    if w == 0.0:
        return 0.0  # a weightless cable is straight whatever its tension

    def distance(s):
        x, z = catenary_curve(horizontal, vertical, length, w, inv_ea, np.asarray(s, float))
        return np.abs(x * h - z * d) / chord

    s = np.linspace(0.0, length, samples)
    values = distance(s)
    k = int(np.argmax(values))
    low, high = s[max(k - 1, 0)], s[min(k + 1, samples - 1)]
    if high <= low:
        return float(values[k])
    refined = minimize_scalar(
        lambda t: -float(distance(t)),
        bounds=(low, high),
        method="bounded",
        options={"xatol": 1e-13 * (1.0 + length)},
    )
    return float(max(values[k], -refined.fun))


def tension_extremes(
    horizontal: float, vertical: float, length: float, w: float
) -> tuple[float, float]:
    """(smallest, largest) tension along the cable: min over the vertical component's range."""
    lower = vertical - w * length
    top = vertical
    nearest_zero = min(max(0.0, min(lower, top)), max(lower, top))
    largest = max(abs(lower), abs(top))
    return math.hypot(horizontal, nearest_zero), math.hypot(horizontal, largest)


# ----------------------------------------------------------------------------------------------
# Statics with sagging cables
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CableStateReference:
    horizontal: FloatArray  # (m,)
    vertical: FloatArray  # (m,) V at the anchor
    length: FloatArray  # (m,) L0
    tension_anchor: FloatArray
    tension_effector: FloatArray
    max_deflection: FloatArray
    residual_force: float
    vertical_error: FloatArray  # what the fsolve reference can guarantee for V (see above)


def cable_states(
    robot: Robot, pose: FloatArray, horizontal: FloatArray, *, deflection: bool = True
) -> CableStateReference:
    """Every per-cable quantity for given H_i, from the fsolve catenary."""
    geometry = pose_geometry(robot, pose)
    w = robot.weight_per_length
    inv_ea = robot.inverse_stiffness
    m = robot.n_cables
    vertical, length, t_anchor, t_effector, deflections, errors = (np.zeros(m) for _ in range(6))
    force = np.array(robot.wrench, dtype=float)
    for i in range(m):
        d, h = float(geometry.horizontal_distance[i]), float(geometry.height[i])
        vertical[i], length[i], errors[i], _ = catenary_from_horizontal_with_error(
            float(horizontal[i]), d, h, float(w[i]), float(inv_ea[i])
        )
        lower = vertical[i] - w[i] * length[i]
        t_anchor[i] = math.hypot(horizontal[i], vertical[i])
        t_effector[i] = math.hypot(horizontal[i], lower)
        if deflection:
            deflections[i] = max_deflection_brute(
                float(horizontal[i]), vertical[i], length[i], d, h, float(w[i]), float(inv_ea[i])
            )
        force += horizontal[i] * geometry.horizontal_unit[i] + np.array([0.0, 0.0, lower])
    return CableStateReference(
        horizontal.copy(),
        vertical,
        length,
        t_anchor,
        t_effector,
        deflections,
        float(np.linalg.norm(force)),
        errors,
    )


def decoupled_horizontal(robot: Robot, pose: FloatArray, tensions: FloatArray) -> FloatArray:
    geometry = pose_geometry(robot, pose)
    return tensions * geometry.horizontal_distance / geometry.chord


@dataclass(frozen=True)
class CoupledReference:
    success: bool
    horizontal: FloatArray
    vertical: FloatArray
    length: FloatArray
    tension_effector: FloatArray
    objective: float
    message: str


def coupled_objective(method: str, tension_effector: FloatArray, lo: float, hi: float) -> float:
    if method == "lp":
        return float(np.sum(tension_effector))
    if method == "min_norm":
        return float(np.linalg.norm(tension_effector))
    if method == "closed_form":
        return float(np.linalg.norm(tension_effector - (lo + hi) / 2))
    raise ValueError(method)


def coupled_reference(
    robot: Robot, pose: FloatArray, method: str, start_horizontal: FloatArray
) -> CoupledReference:
    """SLSQP on (H, V, L0) with the exact catenary and equilibrium as equality constraints."""
    geometry = pose_geometry(robot, pose)
    m = robot.n_cables
    w = robot.weight_per_length.astype(float)
    inv_ea = robot.inverse_stiffness.astype(float)
    lo, hi = (float(v) for v in robot.tension_limits)
    wrench = np.asarray(robot.wrench, dtype=float)
    d, h = geometry.horizontal_distance, geometry.height
    e = geometry.horizontal_unit[:, :2]
    force_scale = max(hi, 1.0)
    length_scale = float(np.max(geometry.chord))
    # a start with a (nearly) slack heavy cable would begin kilometres away from the answer
    start_horizontal = np.maximum(start_horizontal, w * d / 20)
    start = np.zeros(3 * m)
    for i in range(m):
        v, length = catenary_from_horizontal(
            float(start_horizontal[i]), float(d[i]), float(h[i]), float(w[i]), float(inv_ea[i])
        )
        start[i], start[m + i], start[2 * m + i] = start_horizontal[i], v, length
    x0 = start / np.concatenate([np.full(2 * m, force_scale), np.full(m, length_scale)])

    def unpack(x):
        return (x[:m] * force_scale, x[m : 2 * m] * force_scale, x[2 * m :] * length_scale)

    def effector_tension(x):
        horizontal, vertical, length = unpack(x)
        return np.sqrt(horizontal**2 + (vertical - w * length) ** 2)

    def objective(x):
        t = effector_tension(x) / force_scale
        mean = (lo + hi) / 2 / force_scale
        if method == "lp":
            return np.sum(t)
        if method == "min_norm":
            return np.sum(t**2)
        return np.sum((t - mean) ** 2)

    def equalities(x):
        horizontal, vertical, length = unpack(x)
        span_d, span_h = irvine_span(horizontal, vertical, length, w, inv_ea)
        lower = vertical - w * length
        force_xy = horizontal @ e + wrench[:2]
        force_z = np.sum(lower) + wrench[2]
        return np.concatenate(
            [
                (span_d - d) / length_scale,
                (span_h - h) / length_scale,
                force_xy / force_scale,
                [force_z / force_scale],
            ]
        )

    def inequalities(x):
        horizontal, vertical, length = unpack(x)
        lower = vertical - w * length
        # smallest |vertical component| over [lower, vertical]; branches chosen on the real
        # parts so that the complex-step derivative follows the active branch
        lower_r, vertical_r = np.real(lower), np.real(vertical)
        smallest = np.where(
            lower_r * vertical_r <= 0,
            0.0 * lower,
            np.where(np.abs(lower_r) < np.abs(vertical_r), lower, vertical),
        )
        largest = np.where(np.abs(lower_r) > np.abs(vertical_r), lower, vertical)
        t_min2 = (horizontal**2 + smallest**2) / force_scale**2
        t_max2 = (horizontal**2 + largest**2) / force_scale**2
        # no cable longer than 1.5 chords: without this, the closed_form objective (nearest to
        # the mid-range) can be served by a cable hanging in a loop many times its span, a
        # solution of the equations but not what anyone means
        too_long = (MAX_LENGTH_PER_CHORD * geometry.chord - length) / length_scale
        return np.concatenate(
            [
                t_min2 - (lo / force_scale) ** 2,
                (hi / force_scale) ** 2 - t_max2,
                horizontal / force_scale - 1e-9,
                too_long,
            ]
        )

    def jac(func):
        return lambda x: _complex_step_jacobian(func, np.real(x))

    result = minimize(
        objective,
        x0,
        jac=lambda x: _complex_step_jacobian(lambda y: [objective(y)], x)[0],
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": equalities, "jac": jac(equalities)},
            {"type": "ineq", "fun": inequalities, "jac": jac(inequalities)},
        ],
        options={"ftol": 1e-13, "maxiter": 300},
    )
    horizontal, vertical, length = unpack(np.real(result.x))
    t_eff = np.sqrt(horizontal**2 + (vertical - w * length) ** 2)
    eq = np.max(np.abs(equalities(np.real(result.x))))
    ineq = np.min(inequalities(np.real(result.x)))
    # SLSQP often stops on its iteration limit while creeping along the flat equality manifold;
    # the point is still usable if it satisfies every constraint (its objective is then an upper
    # bound of the optimum, and near the optimum only quadratically worse)
    success = eq < 1e-10 and ineq > -1e-10
    return CoupledReference(
        success,
        horizontal,
        vertical,
        length,
        t_eff,
        coupled_objective(method, t_eff, lo, hi),
        str(result.message),
    )


# ----------------------------------------------------------------------------------------------
# Forward kinematics
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForwardReference:
    success: bool
    pose: FloatArray  # (3,)
    horizontal: FloatArray  # (m,)
    vertical: FloatArray  # (m,) V at the anchor
    residual: float  # largest scaled residual of the 3 + 2m equations
    message: str


def _least_norm_tensions(geometry: PoseGeometry, wrench: FloatArray) -> FloatArray:
    return np.linalg.lstsq(geometry.structure, -wrench, rcond=None)[0]


def forward_reference(
    robot: Robot, lengths: FloatArray, start_pose: FloatArray
) -> ForwardReference:
    """fsolve on the 3 + 2m equations of forward kinematics, one pose at a time.

    Unknowns P, H_i, V_i; equations: the Irvine span of cable i (``irvine_span``) equals the
    horizontal distance and height from P to its anchor, and the cable forces balance W.
    Complex-step Jacobian, then Newton polish with it. Starts at ``start_pose`` with the
    least-norm straight tensions there (kept positive) and, for each cable, the V of the
    reference catenary with that H through the start.
    """
    anchors = np.asarray(robot.anchors, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    m = robot.n_cables
    w = robot.weight_per_length.astype(float)
    inv_ea = robot.inverse_stiffness.astype(float)
    wrench = np.asarray(robot.wrench, dtype=float)
    force_scale = max(float(np.linalg.norm(wrench)), 1.0)
    length_scale = float(np.max(lengths))
    start = np.asarray(start_pose, dtype=float)
    geometry = pose_geometry(robot, start)
    tensions = np.maximum(_least_norm_tensions(geometry, wrench), 0.05 * force_scale / m)
    horizontal = tensions * geometry.horizontal_distance / geometry.chord
    vertical = np.array(
        [
            catenary_from_horizontal(
                float(horizontal[i]),
                float(geometry.horizontal_distance[i]),
                float(geometry.height[i]),
                float(w[i]),
                float(inv_ea[i]),
            )[0]
            for i in range(m)
        ]
    )
    x0 = np.concatenate([start, horizontal / force_scale, vertical / force_scale])

    def residual(x):
        pose, H, V = x[:3], x[3 : 3 + m] * force_scale, x[3 + m :] * force_scale
        dx, dy, dz = (anchors[:, k] - pose[k] for k in range(3))
        d = np.sqrt(dx * dx + dy * dy)
        span_d, span_h = irvine_span(H, V, lengths, w, inv_ea)
        lower = V - w * lengths
        force = np.array([np.sum(H * dx / d), np.sum(H * dy / d), np.sum(lower)]) + wrench
        return np.concatenate(
            [(span_d - d) / length_scale, (span_h - dz) / length_scale, force / force_scale]
        )

    def real(x):
        return np.real(residual(x.astype(complex)))

    def jacobian(x):
        return _complex_step_jacobian(residual, x)

    with np.errstate(all="ignore"):
        x, _info, _ier, message = fsolve(real, x0, fprime=jacobian, xtol=1e-14, full_output=True)
        for _ in range(4):
            f = real(x)
            if not np.all(np.isfinite(f)):
                break
            try:
                x = x - np.linalg.solve(jacobian(x), f)
            except np.linalg.LinAlgError:
                break
        f = real(x)
    size = float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else math.inf
    H = x[3 : 3 + m] * force_scale
    success = size <= 1e-12 and bool(np.all(H > 0))
    return ForwardReference(success, x[:3].copy(), H, x[3 + m :] * force_scale, size, str(message))


def reference_stiffness(
    robot: Robot, lengths: FloatArray, pose: FloatArray, step: float = 1e-8
) -> FloatArray:
    """K = -dF/dP (3, 3) by central differences of the net force on P, each cable solved by the
    fsolve catenary for its length (so every cable stays on its catenary)."""

    def force(point):
        geometry = pose_geometry(robot, point)
        total = np.array(robot.wrench, dtype=float)
        for i in range(robot.n_cables):
            H, V = catenary_from_length(
                float(lengths[i]),
                float(geometry.horizontal_distance[i]),
                float(geometry.height[i]),
                float(robot.weight_per_length[i]),
                float(robot.inverse_stiffness[i]),
            )
            lower = V - robot.weight_per_length[i] * lengths[i]
            total += H * geometry.horizontal_unit[i] + np.array([0.0, 0.0, lower])
        return total

    columns = []
    for k in range(3):
        shift = np.zeros(3)
        shift[k] = step
        columns.append(-(force(pose + shift) - force(pose - shift)) / (2 * step))
    return np.array(columns).T


def straight_least_squares(robot: Robot, lengths: FloatArray, start_pose: FloatArray) -> FloatArray:
    """argmin_P sum_i (|A_i - P| - L0_i)^2 by scipy's least_squares (trust region)."""
    anchors = np.asarray(robot.anchors, dtype=float)

    def residual(pose):
        return np.linalg.norm(anchors - pose[None, :], axis=1) - lengths

    result = least_squares(
        residual,
        np.asarray(start_pose, dtype=float),
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        method="lm",
    )
    pose = np.asarray(result.x)
    # MINPACK stops on its ftol with a gradient of ~1e-8: finish by Gauss-Newton
    for _ in range(20):
        vectors = anchors - pose[None, :]
        jacobian = -vectors / np.linalg.norm(vectors, axis=1)[:, None]
        pose = pose - np.linalg.lstsq(jacobian, residual(pose), rcond=None)[0]
    return pose


def straight_elastic_equilibrium(
    robot: Robot, lengths: FloatArray, start_pose: FloatArray
) -> tuple[bool, FloatArray]:
    """fsolve on the 3 force equations of straight elastic cables, T = EA max(c / L0 - 1, 0)."""
    anchors = np.asarray(robot.anchors, dtype=float)
    stiffness = 1.0 / robot.inverse_stiffness
    wrench = np.asarray(robot.wrench, dtype=float)

    def force(pose):
        vectors = anchors - pose[None, :]
        chord = np.linalg.norm(vectors, axis=1)
        tension = stiffness * np.maximum(chord / lengths - 1.0, 0.0)
        return (tension[:, None] * vectors / chord[:, None]).sum(axis=0) + wrench

    pose, _info, _ier, _msg = fsolve(
        force, np.asarray(start_pose, dtype=float), xtol=1e-14, full_output=True
    )
    scale = 1.0 + float(np.linalg.norm(wrench))
    return bool(np.max(np.abs(force(pose))) <= 1e-9 * scale), pose
