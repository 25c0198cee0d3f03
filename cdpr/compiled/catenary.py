"""Irvine's elastic catenary, one cable at a time: the scalar form of :mod:`cdpr.catenary`.

Every function mirrors the numpy function of the same name (formulas, branches and the Newton
iterations' stopping rules per cable), so that the results agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from cdpr.catenary import NEWTON_MAX_ITER, NEWTON_POLISH, NEWTON_RTOL
from cdpr.compiled._jit import jit
from cdpr.types import FloatArray

INF = math.inf
NAN = math.nan


@jit
def fmax(a: float, b: float) -> float:
    """np.maximum: NaN if either is NaN."""
    if a != a or b != b:
        return NAN
    return a if a >= b else b


@jit
def fmin(a: float, b: float) -> float:
    """np.minimum: NaN if either is NaN."""
    if a != a or b != b:
        return NAN
    return a if a <= b else b


@jit
def clip(x: float, low: float, high: float) -> float:
    """np.clip(x, low, high) = minimum(maximum(x, low), high)."""
    return fmin(fmax(x, low), high)


@jit
def isfinite(x: float) -> bool:
    return not (math.isinf(x) or math.isnan(x))


@jit
def terms(
    H: float, V: float, L0: float, w: float
) -> tuple[float, float, float, float, float, float]:
    """(effector_force, root_anchor, root_effector, span, rise, slope) of ``catenary._terms``."""
    Vb = V - w * L0
    root_a = math.sqrt(H * H + V * V)
    root_p = math.sqrt(H * H + Vb * Vb)
    rise = L0 * (V + Vb) / (root_a + root_p)
    abs_v = abs(V)
    abs_vb = abs(Vb)
    shape = H * (abs_v + abs_vb) / (abs_v * root_p + abs_vb * root_a)
    q = (w * L0 / H) * shape
    if abs(q) <= 1e-8:
        q_ratio = 1.0 - q * q / 6.0
    else:
        q_ratio = math.asinh(q) / q
    span = L0 * shape * q_ratio
    slope = H * H * L0 * (V + Vb) / ((V * root_p + Vb * root_a) * root_a * root_p)
    if not (V * Vb > 0):
        a = V / H
        b = Vb / H
        if abs(a) < 1e-2 and abs(b) < 1e-2:
            s2 = a * a + a * b + b * b
            s4 = (a * a + b * b) * s2 - a * b * a * b
            s6 = (a * a + b * b) * s4 - a * a * b * b * s2
            span = L0 * (1.0 - s2 / 6.0 + 3.0 * s4 / 40.0 - 5.0 * s6 / 112.0)
            slope = (L0 / H) * (1.0 - s2 / 2.0 + 3.0 * s4 / 8.0 - 5.0 * s6 / 16.0)
        else:
            span = (H / w) * (math.asinh(a) - math.asinh(b))
            slope = (V / root_a - Vb / root_p) / w
    return Vb, root_a, root_p, span, rise, slope


@jit
def inextensible_given_horizontal(H: float, d: float, h: float, w: float) -> tuple[float, float]:
    """(V, L0) of ``catenary.inextensible_given_horizontal``."""
    half = 0.5 * w * d / H
    sinh_half = math.sinh(half)
    cosh_half = math.sqrt(1.0 + sinh_half * sinh_half)
    if half < 1e-4:
        sinhc = 1.0 + half * half / 6.0
    else:
        sinhc = sinh_half / half
    q = h / (d * sinhc)
    cosh_beta = math.sqrt(1.0 + q * q)
    L0 = d * sinhc * cosh_beta
    V = H * (q * cosh_half + cosh_beta * sinh_half)
    return V, L0


@jit
def newton_given_horizontal_batch(
    H: FloatArray,
    d: FloatArray,
    h: FloatArray,
    w: FloatArray,
    inv_ea: FloatArray,
    V: FloatArray,
    L0: FloatArray,
    converged: np.ndarray,
) -> None:
    """``catenary._newton_given_horizontal`` on arrays, in place, with the reference's stopping
    rule for the whole batch: every cable steps until all are within tolerance, then once more
    (a cable's last digits depend on how many steps it took, so the batch's rule is kept)."""
    k = H.shape[0]
    done = np.zeros(k, dtype=np.bool_)
    step_v = np.empty(k)
    step_l = np.empty(k)
    polish = NEWTON_POLISH
    for _ in range(NEWTON_MAX_ITER):
        all_done = True
        for i in range(k):
            Vb, root_a, root_p, span, rise, slope = terms(H[i], V[i], L0[i], w[i])
            e = inv_ea[i]
            f_span = H[i] * L0[i] * e + span - d[i]
            f_rise = (V[i] * L0[i] - 0.5 * w[i] * L0[i] * L0[i]) * e + rise - h[i]
            size = (1.0 + math.hypot(d[i], h[i])) + (H[i] + abs(V[i])) * L0[i] * e
            done[i] = fmax(abs(f_span), abs(f_rise)) <= NEWTON_RTOL * size
            all_done = all_done and done[i]
            j11 = -H[i] * rise / (root_a * root_p)
            j12 = H[i] * e + H[i] / root_p
            j21 = L0[i] * e + slope
            j22 = Vb * (e + 1.0 / root_p)
            det = j11 * j22 - j12 * j21
            step_v[i] = (j22 * f_span - j12 * f_rise) / det
            step_l[i] = (j11 * f_rise - j21 * f_span) / det
        if all_done:
            if polish == 0:
                break
            polish -= 1
        for i in range(k):
            V[i] = V[i] - (step_v[i] if isfinite(step_v[i]) else 0.0)
            L0[i] = fmax(L0[i] - (step_l[i] if isfinite(step_l[i]) else 0.0), 0.5 * L0[i])
    for i in range(k):
        converged[i] = done[i] and isfinite(V[i]) and isfinite(L0[i])


@jit
def vertical_cable_length(tension: float, h: float, w: float, inv_ea: float) -> float:
    """``catenary.vertical_cable_length`` for one cable."""
    a = 0.5 * w * inv_ea
    b = 1.0 + tension * inv_ea
    return 2.0 * h / (b + math.sqrt(b * b + 4.0 * a * h))


@jit
def max_deflection(
    H: float, V: float, L0: float, d: float, h: float, w: float, inv_ea: float
) -> float:
    """``catenary.max_deflection`` for one cable."""
    Vb = V - w * L0
    chord = math.hypot(d, h)
    safe_chord = chord if chord > 0 else 1.0
    a = H / w
    k = h / d
    b = Vb / H
    root_k = chord / d
    root_b = math.sqrt(1.0 + b * b)
    if inv_ea > 0 or not (a <= 1e6):
        s_star = (H * k - Vb) / w
        s_star = clip(s_star if isfinite(s_star) else 0.0, 0.0, L0)
        _, _, _, span, rise, _ = terms(H, Vb + w * s_star, s_star, w)
        xs = H * s_star * inv_ea + span
        zs = (Vb * s_star + 0.5 * w * s_star * s_star) * inv_ea + rise
        deflection = (h * xs - d * zs) / safe_chord
    else:
        x = a * math.asinh(k * root_b - b * root_k)
        z = a * (root_k - root_b)
        deflection = (h * x - d * z) / safe_chord
    if w > 0 and d > 0:
        return fmax(deflection, 0.0)
    return 0.0


@jit
def closure_given_length(
    H: float, V: float, L0: float, d: float, h: float, w: float, inv_ea: float
) -> tuple[float, float, float, float, float, float]:
    """(span_residual, rise_residual, span_by_h, span_by_v, rise_by_v, effector_force) of
    ``catenary.closure_given_length`` for one cable."""
    Vb, root_a, root_p, span, rise, slope = terms(H, V, L0, w)
    f_span = H * L0 * inv_ea + span - d
    f_rise = (V * L0 - 0.5 * w * L0 * L0) * inv_ea + rise - h
    stretch = L0 * inv_ea
    return (
        f_span,
        f_rise,
        stretch + span / H - slope,
        -H * rise / (root_a * root_p),
        stretch + slope,
        Vb,
    )
