"""Irvine's elastic catenary (seed eq. 5-6; docs/physics.md), elementwise over any array shape.

In the vertical plane of a cable, the end effector P is the origin and the anchor lies at
horizontal distance ``d >= 0`` and height ``h`` (negative when the anchor is below P). ``L0`` is
the unstrained length, ``w = rho g`` the weight per unstrained length, ``inv_ea = 1/EA`` (zero for
an inextensible cable), ``H > 0`` the horizontal force and ``V`` the vertical force with which the
anchor holds the cable up; ``V - w L0`` is the vertical force the cable exerts upward on P:

    d = H L0 / EA + (H / w) [asinh(V / H) - asinh((V - w L0) / H)]
    h = (V L0 - w L0^2 / 2) / EA + (1 / w) [sqrt(H^2 + V^2) - sqrt(H^2 + (V - w L0)^2)]

Both brackets are evaluated in forms free of cancellation, so that ``w -> 0`` tends smoothly to the
straight cable instead of losing digits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cdpr.types import FloatArray

NEWTON_MAX_ITER = 50
NEWTON_RTOL = 1e-13
# Newton steps taken after every residual is within NEWTON_RTOL: each costs one evaluation and
# brings ill-conditioned (nearly vertical, nearly taut) cables to the last digits.
NEWTON_POLISH = 1


class _Terms(NamedTuple):
    effector_force: FloatArray  # Vb = V - w L0
    root_anchor: FloatArray  # sqrt(H^2 + V^2)
    root_effector: FloatArray  # sqrt(H^2 + Vb^2)
    span_term: FloatArray  # (H/w) [asinh(V/H) - asinh(Vb/H)]
    rise_term: FloatArray  # (1/w) [sqrt(H^2+V^2) - sqrt(H^2+Vb^2)]
    slope_term: FloatArray  # (1/w) [V/sqrt(H^2+V^2) - Vb/sqrt(H^2+Vb^2)]


def _terms(H: FloatArray, V: FloatArray, L0: FloatArray, w: FloatArray) -> _Terms:
    """The catenary brackets of a cable of unstrained length L0, stably for small w L0 / H."""
    # Each branch is computed everywhere and selected with np.where: the unselected values may
    # overflow (a slack cable with H -> 0) without meaning anything.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _terms_unchecked(H, V, L0, w)


def _same_shape(arrays: tuple[object, ...]) -> bool:
    """All float64 arrays of one shape, at least 1-D: nothing to broadcast."""
    first = arrays[0]
    return (
        isinstance(first, np.ndarray)
        and first.ndim > 0
        and all(
            isinstance(a, np.ndarray) and a.shape == first.shape and a.dtype == np.float64
            for a in arrays
        )
    )


def _terms_unchecked(H: FloatArray, V: FloatArray, L0: FloatArray, w: FloatArray) -> _Terms:
    shape_out = np.shape(H)
    if not _same_shape((H, V, L0, w)):
        shape_out = np.broadcast_shapes(*(np.shape(x) for x in (H, V, L0, w)))
        H, V, L0, w = np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(x, dtype=np.float64)) for x in (H, V, L0, w))
        )
    Vb = V - w * L0
    root_a = np.sqrt(H * H + V * V)
    root_p = np.sqrt(H * H + Vb * Vb)
    # sqrt(H^2+V^2) - sqrt(H^2+Vb^2) = w L0 (V + Vb) / (root_a + root_p)
    rise = L0 * (V + Vb) / (root_a + root_p)
    # Ends of the same sign (no lowest point between them), the common case:
    # asinh(a) - asinh(b) = asinh(q), q = (a - b)(|a| + |b|) / (|a| sqrt(1+b^2) + |b| sqrt(1+a^2))
    # with a = V/H, b = Vb/H and a - b = w L0 / H factored out, so that no digit is lost when
    # w L0 << H.
    abs_v = np.abs(V)
    abs_vb = np.abs(Vb)
    shape = H * (abs_v + abs_vb) / (abs_v * root_p + abs_vb * root_a)
    q = (w * L0 / H) * shape
    small = np.abs(q) <= 1e-8
    q_ratio = np.arcsinh(q) / np.where(small, 1.0, q)
    q_ratio = np.where(small, 1.0 - q * q / 6.0, q_ratio)
    span = L0 * shape * q_ratio
    # (1/w) [V/root_a - Vb/root_p] = H^2 L0 (V + Vb) / ((V root_p + Vb root_a) root_a root_p)
    slope = H * H * L0 * (V + Vb) / ((V * root_p + Vb * root_a) * root_a * root_p)
    other = ~(V * Vb > 0)
    if np.any(other):
        span = span.copy()
        slope = slope.copy()
        Ho, Vo, Vbo, Lo, wo = H[other], V[other], Vb[other], L0[other], w[other]
        ra, rp = root_a[other], root_p[other]
        a, b = Vo / Ho, Vbo / Ho
        # The lowest point lies between the ends. Nearly horizontal cable: the series
        # asinh(a) - asinh(b) = (a - b)(1 - s2/6 + 3 s4/40 - 5 s6/112), s_k = sum_{i+j=k} a^i b^j,
        # keeps the digits that (H/w)(asinh a - asinh b) loses.
        near = np.maximum(np.abs(a), np.abs(b)) < 1e-2
        a_n = np.where(near, a, 0.0)
        b_n = np.where(near, b, 0.0)
        s2 = a_n * a_n + a_n * b_n + b_n * b_n
        s4 = (a_n * a_n + b_n * b_n) * s2 - a_n * b_n * a_n * b_n
        s6 = (a_n * a_n + b_n * b_n) * s4 - a_n * a_n * b_n * b_n * s2
        span_series = Lo * (1.0 - s2 / 6.0 + 3.0 * s4 / 40.0 - 5.0 * s6 / 112.0)
        slope_series = (Lo / Ho) * (1.0 - s2 / 2.0 + 3.0 * s4 / 8.0 - 5.0 * s6 / 16.0)
        span_direct = (Ho / wo) * (np.arcsinh(a) - np.arcsinh(b))
        slope_direct = (Vo / ra - Vbo / rp) / wo
        span[other] = np.where(near, span_series, span_direct)
        slope[other] = np.where(near, slope_series, slope_direct)
    return _Terms(*(x.reshape(shape_out) for x in (Vb, root_a, root_p, span, rise, slope)))


def _residuals(H, V, L0, d, h, w, inv_ea, terms: _Terms) -> tuple[FloatArray, FloatArray]:
    f_span = H * L0 * inv_ea + terms.span_term - d
    f_rise = (V * L0 - 0.5 * w * L0 * L0) * inv_ea + terms.rise_term - h
    return f_span, f_rise


@dataclass(frozen=True)
class CatenaryFromH:
    """Solution of the catenary given its horizontal force.

    Attributes
    ----------
    vertical_force : array, N
        V, the vertical force at the anchor.
    cable_length : array, m
        L0, the unstrained length.
    converged : bool array
    """

    vertical_force: FloatArray
    cable_length: FloatArray
    converged: np.ndarray


@dataclass(frozen=True)
class CatenaryFromLength:
    """Solution of the catenary given its unstrained length (the forward problem)."""

    horizontal_tension: FloatArray
    vertical_force: FloatArray
    converged: np.ndarray


def _broadcast(*arrays: ArrayLike) -> list[FloatArray]:
    return [np.asarray(a, dtype=np.float64) for a in np.broadcast_arrays(*arrays)]


def inextensible_given_horizontal(H, d, h, w) -> tuple[FloatArray, FloatArray]:
    """Closed form (V, L0) of the inextensible catenary through (0, 0) and (d, h), d > 0.

    With a = H / w, s = d / (2 a) and beta = asinh(h / (2 a sinh s)):
    L0 = 2 a sinh(s) cosh(beta) and V = H sinh(beta + s), evaluated with one sinh and two roots.
    """
    half = 0.5 * w * d / H
    sinh_half = np.sinh(half)
    cosh_half = np.sqrt(1.0 + sinh_half * sinh_half)
    # sinh(s)/s, exact to rounding for small s
    small = half < 1e-4
    sinhc = np.where(small, 1.0 + half * half / 6.0, sinh_half / np.where(small, 1.0, half))
    q = h / (d * sinhc)  # sinh(beta)
    cosh_beta = np.sqrt(1.0 + q * q)
    L0 = d * sinhc * cosh_beta
    V = H * (q * cosh_half + cosh_beta * sinh_half)
    return V, L0


def solve_given_horizontal(
    H: ArrayLike, d: ArrayLike, h: ArrayLike, w: ArrayLike, inv_ea: ArrayLike
) -> CatenaryFromH:
    """Vertical force V at the anchor and unstrained length L0 of a cable with horizontal force H.

    Inextensible cables (``inv_ea == 0``) use the closed form; elastic ones a Newton solve in
    (V, L0) with the analytic Jacobian, started from the inextensible answer. ``d`` must be > 0
    (a vertical cable has H = 0: see :func:`vertical_cable_length`).
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return _solve_given_horizontal(*_broadcast(H, d, h, w, inv_ea))


def _solve_given_horizontal(
    Hb: FloatArray, db: FloatArray, hb: FloatArray, wb: FloatArray, eb: FloatArray
) -> CatenaryFromH:
    V, L0 = inextensible_given_horizontal(Hb, db, hb, wb)
    converged = np.isfinite(V) & np.isfinite(L0) & (Hb > 0) & (db > 0)
    elastic = (eb > 0) & (Hb > 0) & (db > 0)
    if np.any(elastic):
        V = np.array(V, copy=True)
        L0 = np.array(L0, copy=True)
        converged = np.array(converged, copy=True)
        H_e, d_e, h_e, w_e, e_e = Hb[elastic], db[elastic], hb[elastic], wb[elastic], eb[elastic]
        V0, L00 = V[elastic], L0[elastic]
        # Start from the inextensible cable shortened by its mean stretch, T_mean L0 / EA.
        mean_tension = 0.5 * (np.hypot(H_e, V0) + np.hypot(H_e, V0 - w_e * L00))
        L00 = L00 / (1.0 + mean_tension * e_e)
        # A very slack cable: its stretch alone, H L0 / EA <= d, bounds the unstrained length,
        # so start from that bound (the inextensible length can be astronomically long).
        stretch_bound = d_e / (H_e * e_e)
        slack = ~np.isfinite(L00) | (L00 > 0.5 * stretch_bound)
        L00 = np.where(slack, 0.9 * stretch_bound, L00)
        V0 = np.where(slack, 0.5 * w_e * L00 + H_e * h_e / d_e, V0)
        V_e, L0_e, ok = _newton_given_horizontal(H_e, d_e, h_e, w_e, e_e, V0, L00)
        V[elastic], L0[elastic] = V_e, L0_e
        converged[elastic] = ok
    return CatenaryFromH(vertical_force=V, cable_length=L0, converged=converged)


def _newton_given_horizontal(H, d, h, w, inv_ea, V, L0):
    scale = 1.0 + np.hypot(d, h)
    done = np.zeros(H.shape, dtype=bool)
    polish = NEWTON_POLISH
    for _ in range(NEWTON_MAX_ITER):
        t = _terms(H, V, L0, w)
        f_span, f_rise = _residuals(H, V, L0, d, h, w, inv_ea, t)
        # Relative to the size of the terms: a stretch-dominated cable can be very long.
        size = scale + (H + np.abs(V)) * L0 * inv_ea
        done = np.maximum(np.abs(f_span), np.abs(f_rise)) <= NEWTON_RTOL * size
        if np.all(done):
            if polish == 0:
                break
            polish -= 1
        # Jacobian of (f_span, f_rise) with respect to (V, L0)
        j11 = -H * t.rise_term / (t.root_anchor * t.root_effector)
        j12 = H * inv_ea + H / t.root_effector
        j21 = L0 * inv_ea + t.slope_term
        j22 = t.effector_force * (inv_ea + 1.0 / t.root_effector)
        det = j11 * j22 - j12 * j21
        step_v = (j22 * f_span - j12 * f_rise) / det
        step_l = (j11 * f_rise - j21 * f_span) / det
        V = V - np.where(np.isfinite(step_v), step_v, 0.0)
        L0 = np.maximum(L0 - np.where(np.isfinite(step_l), step_l, 0.0), 0.5 * L0)
    converged = done & np.isfinite(V) & np.isfinite(L0)
    return V, L0, converged


def horizontal_derivatives(
    H: FloatArray, V: FloatArray, L0: FloatArray, w: FloatArray, inv_ea: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """dV/dH and dL0/dH along solutions of fixed (d, h), by implicit differentiation."""
    t = _terms(H, V, L0, w)
    j11 = -H * t.rise_term / (t.root_anchor * t.root_effector)  # d f_span / dV
    j12 = H * inv_ea + H / t.root_effector  # d f_span / dL0
    j21 = L0 * inv_ea + t.slope_term  # d f_rise / dV
    j22 = t.effector_force * (inv_ea + 1.0 / t.root_effector)  # d f_rise / dL0
    g1 = L0 * inv_ea + t.span_term / H - t.slope_term  # d f_span / dH
    g2 = j11  # d f_rise / dH (the Jacobian is symmetric in (H, V))
    det = j11 * j22 - j12 * j21
    dV = -(j22 * g1 - j12 * g2) / det
    dL0 = -(j11 * g2 - j21 * g1) / det
    return dV, dL0


def vertical_cable_length(
    effector_tension: ArrayLike, h: ArrayLike, w: ArrayLike, inv_ea: ArrayLike
) -> FloatArray:
    """Unstrained length of a vertical cable (d = 0) hanging from an anchor a height h > 0 above P.

    h = L0 + (T_P L0 + w L0^2 / 2) / EA, with T_P the tension at P.
    """
    T, hh, ww, e = _broadcast(effector_tension, h, w, inv_ea)
    a = 0.5 * ww * e
    b = 1.0 + T * e
    # positive root of a L0^2 + b L0 - h = 0, in the form stable for a -> 0
    return 2.0 * hh / (b + np.sqrt(b * b + 4.0 * a * hh))


def solve_given_length(
    L0: ArrayLike, d: ArrayLike, h: ArrayLike, w: ArrayLike, inv_ea: ArrayLike
) -> CatenaryFromLength:
    """Horizontal force H and anchor vertical force V of a cable of unstrained length L0.

    Newton's method in (H, V) with the analytic Jacobian, from Irvine's initial guess. Where the
    cable cannot span the points (an inextensible cable shorter than its chord) or Newton fails,
    ``converged`` is False.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return _solve_given_length(*_broadcast(L0, d, h, w, inv_ea))


def _solve_given_length(
    Lb: FloatArray, db: FloatArray, hb: FloatArray, wb: FloatArray, eb: FloatArray
) -> CatenaryFromLength:
    chord2 = db * db + hb * hb
    with np.errstate(divide="ignore", invalid="ignore"):
        slack = (Lb * Lb - hb * hb) / (db * db)
        lam = np.where(Lb * Lb > chord2, np.sqrt(np.maximum(3.0 * (slack - 1.0), 0.0)), 0.2)
        lam = np.where(np.isfinite(lam) & (lam > 1e-3), lam, 0.2)
        H = np.abs(wb * db / (2.0 * lam))
        V = 0.5 * wb * (hb / np.tanh(lam) + Lb)
    # For a very light cable the guess is poor: start from the straight, stretched cable instead.
    chord = np.sqrt(chord2)
    straight_tension = np.where(
        eb > 0, (chord / np.where(Lb > 0, Lb, 1.0) - 1.0) / np.where(eb > 0, eb, 1.0), 0.0
    )
    light = (H <= 0) | ~np.isfinite(H)
    H = np.where(light, np.maximum(straight_tension, 1.0) * db / np.where(chord > 0, chord, 1.0), H)
    V = np.where(
        light, np.maximum(straight_tension, 1.0) * hb / np.where(chord > 0, chord, 1.0) + wb * Lb, V
    )
    scale = 1.0 + chord
    done = np.zeros(H.shape, dtype=bool)
    valid = (db > 0) & (Lb > 0) & np.isfinite(Lb)
    H = np.where(valid, H, 1.0)
    V = np.where(valid, V, 0.0)
    polish = NEWTON_POLISH
    for _ in range(NEWTON_MAX_ITER):
        c = _closure(H, V, Lb, db, hb, wb, eb)
        f_span, f_rise = c.span_residual, c.rise_residual
        done = np.maximum(np.abs(f_span), np.abs(f_rise)) <= NEWTON_RTOL * scale
        if np.all(done | ~valid):
            if polish == 0:
                break
            polish -= 1
        det = c.span_by_h * c.rise_by_v - c.span_by_v * c.span_by_v
        step_h = (c.rise_by_v * f_span - c.span_by_v * f_rise) / det
        step_v = (c.span_by_h * f_rise - c.span_by_v * f_span) / det
        # Keep H positive: never step more than 90 % of the way to zero.
        ratio = np.where(step_h > 0.9 * H, 0.9 * H / np.where(step_h != 0, step_h, 1.0), 1.0)
        # Converged rows take their (tiny) Newton steps too: the polish after convergence.
        move = valid & np.isfinite(step_h) & np.isfinite(step_v)
        H = np.where(move, H - ratio * step_h, H)
        V = np.where(move, V - ratio * step_v, V)
    converged = done & valid & np.isfinite(H) & np.isfinite(V) & (H > 0)
    H = np.where(converged, H, np.nan)
    V = np.where(converged, V, np.nan)
    return CatenaryFromLength(horizontal_tension=H, vertical_force=V, converged=converged)


class LengthClosure(NamedTuple):
    """How a cable of given unstrained length misses its span, and the Jacobian in (H, V).

    Attributes
    ----------
    span_residual, rise_residual : arrays, m
        The catenary's horizontal and vertical reach from P minus (d, h): zero when the cable
        of length L0 with forces (H, V) ends exactly at its anchor.
    span_by_h, span_by_v, rise_by_v : arrays, m/N
        d span / dH, d span / dV (= d rise / dH: the Jacobian is symmetric, being the Hessian
        of the cable's complementary energy) and d rise / dV, at fixed L0.
    effector_force : array, N
        V - w L0, the vertical force of the cable on P (upward).
    """

    span_residual: FloatArray
    rise_residual: FloatArray
    span_by_h: FloatArray
    span_by_v: FloatArray
    rise_by_v: FloatArray
    effector_force: FloatArray


def closure_given_length(
    H: ArrayLike,
    V: ArrayLike,
    L0: ArrayLike,
    d: ArrayLike,
    h: ArrayLike,
    w: ArrayLike,
    inv_ea: ArrayLike,
) -> LengthClosure:
    """Residuals of Irvine's two equations for a cable of unstrained length L0 and their
    Jacobian in (H, V), elementwise (H > 0): one Newton step of :func:`solve_given_length`, or
    one cable's block of forward kinematics."""
    arrays = (H, V, L0, d, h, w, inv_ea)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return _closure(*(arrays if _same_shape(arrays) else _broadcast(*arrays)))


def _closure(
    H: FloatArray,
    V: FloatArray,
    L0: FloatArray,
    d: FloatArray,
    h: FloatArray,
    w: FloatArray,
    inv_ea: FloatArray,
) -> LengthClosure:
    t = _terms(H, V, L0, w)
    f_span, f_rise = _residuals(H, V, L0, d, h, w, inv_ea, t)
    stretch = L0 * inv_ea
    return LengthClosure(
        span_residual=f_span,
        rise_residual=f_rise,
        span_by_h=stretch + t.span_term / H - t.slope_term,
        span_by_v=-H * t.rise_term / (t.root_anchor * t.root_effector),
        rise_by_v=stretch + t.slope_term,
        effector_force=t.effector_force,
    )


def tension_at_anchor(H: ArrayLike, V: ArrayLike) -> FloatArray:
    """sqrt(H^2 + V^2), N."""
    return np.hypot(H, V)


def tension_at_effector(H: ArrayLike, V: ArrayLike, L0: ArrayLike, w: ArrayLike) -> FloatArray:
    """sqrt(H^2 + (V - w L0)^2), N."""
    return np.hypot(H, np.asarray(V) - np.asarray(w) * np.asarray(L0))


def tension_extremes(
    H: ArrayLike, V: ArrayLike, L0: ArrayLike, w: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Smallest and largest tension along the cable, N.

    The tension sqrt(H^2 + (Vb + w s)^2) is convex in the arclength s: its largest value is at an
    end, its smallest is H where the lowest point of the curve lies between the ends.
    """
    Hb, Vb_anchor, Lb, wb = _broadcast(H, V, L0, w)
    at_anchor = np.hypot(Hb, Vb_anchor)
    effector_force = Vb_anchor - wb * Lb
    at_effector = np.hypot(Hb, effector_force)
    lowest_inside = (effector_force < 0) & (Vb_anchor > 0)
    smallest = np.where(lowest_inside, Hb, np.minimum(at_anchor, at_effector))
    return smallest, np.maximum(at_anchor, at_effector)


def _point_at(H, Vb, s, w, inv_ea) -> tuple[FloatArray, FloatArray]:
    """In-plane (x, z) of the point at unstrained arclength s from P."""
    t = _terms(H, Vb + w * s, s, w)
    x = H * s * inv_ea + t.span_term
    z = (Vb * s + 0.5 * w * s * s) * inv_ea + t.rise_term
    return x, z


def max_deflection(
    H: ArrayLike,
    V: ArrayLike,
    L0: ArrayLike,
    d: ArrayLike,
    h: ArrayLike,
    w: ArrayLike,
    inv_ea: ArrayLike,
) -> FloatArray:
    """Largest perpendicular distance between the cable and its chord, m.

    It lies where the tangent (H, Vb + w s) is parallel to the chord (d, h).
    """
    arrays = _broadcast(H, V, L0, d, h, w, inv_ea)
    shape = arrays[0].shape
    Hb, Vab, Lb, db, hb, wb, eb = (np.atleast_1d(a) for a in arrays)
    Vb = Vab - wb * Lb
    chord = np.hypot(db, hb)
    safe_chord = np.where(chord > 0, chord, 1.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # Inextensible and not too light: the tangent slope h/d is reached at
        # x = a (asinh(h/d) - asinh(Vb/H)), z = a (sqrt(1 + (h/d)^2) - sqrt(1 + (Vb/H)^2)), a = H/w,
        # a difference that loses about log10(a) digits: a <= 1e6 keeps errors below 1e-10 m.
        a = Hb / wb
        k = hb / db
        b = Vb / Hb
        root_k = chord / db  # sqrt(1 + k^2)
        root_b = np.sqrt(1.0 + b * b)
        x = a * np.arcsinh(k * root_b - b * root_k)  # a (asinh k - asinh b)
        z = a * (root_k - root_b)
        deflection = (hb * x - db * z) / safe_chord
        slow = (eb > 0) | ~(a <= 1e6)
        if np.any(slow):
            s_star = (Hb[slow] * k[slow] - Vb[slow]) / wb[slow]
            s_star = np.clip(np.where(np.isfinite(s_star), s_star, 0.0), 0.0, Lb[slow])
            xs, zs = _point_at(Hb[slow], Vb[slow], s_star, wb[slow], eb[slow])
            deflection[slow] = (hb[slow] * xs - db[slow] * zs) / safe_chord[slow]
    return np.where((wb > 0) & (db > 0), np.maximum(deflection, 0.0), 0.0).reshape(shape)


def profile(
    H: ArrayLike, V: ArrayLike, L0: ArrayLike, w: ArrayLike, inv_ea: ArrayLike, n_points: int = 50
) -> tuple[FloatArray, FloatArray]:
    """In-plane coordinates (x, z) of ``n_points`` points from P (s = 0) to the anchor (s = L0).

    Returns two arrays of shape ``broadcast(H, V, L0, w, inv_ea).shape + (n_points,)``.
    """
    if n_points < 2:
        raise ValueError(f"`n_points` must be >= 2, got {n_points}")
    Hb, Vab, Lb, wb, eb = _broadcast(H, V, L0, w, inv_ea)
    fraction = np.linspace(0.0, 1.0, n_points)
    s = Lb[..., None] * fraction
    Vb = (Vab - wb * Lb)[..., None]
    return _point_at(Hb[..., None], Vb, s, wb[..., None], eb[..., None])


def elastic_stretch(
    H: ArrayLike, V: ArrayLike, L0: ArrayLike, w: ArrayLike, inv_ea: ArrayLike
) -> FloatArray:
    """The elastic elongation e = (1/EA) integral of T over the unstrained length, m: the
    stretched cable is L0 + e long. Zero for an inextensible cable.

    With T(s) = sqrt(H^2 + (V - w s)^2): e = (L0 sqrt(H^2+V^2) + Vb rise + H span) / (2 EA), Vb =
    V - w L0 and ``rise``, ``span`` the catenary brackets (stable as w -> 0, where e = T L0 / EA);
    a vertical cable (H = 0) gives e = L0 (V + Vb) / (2 EA).
    """
    Hb, Vb_, Lb, wb, eb = _broadcast(H, V, L0, w, inv_ea)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        t = _terms(np.where(Hb > 0, Hb, 1.0), Vb_, Lb, wb)
        sloped = Lb * t.root_anchor + t.effector_force * t.rise_term + Hb * t.span_term
        vertical = Lb * (Vb_ + (Vb_ - wb * Lb))
        return np.asarray(0.5 * eb * np.where(Hb > 0, sloped, vertical))
