"""The start of the sagging solve: the equilibrium linearised about the straight-cable pose."""

from __future__ import annotations

import numpy as np

from cdpr import catenary
from cdpr.forward.chords import Cables, Chords, chords, least_norm_tensions
from cdpr.forward.newton import MAX_MOVE
from cdpr.forward.rows import rows_all, rows_any, rows_max, rows_min, rows_sum
from cdpr.linalg import cofactor_null_vector, solve_symmetric3
from cdpr.robot import Robot
from cdpr.types import FloatArray

BRACKET_NODES = 8
BRACKET_REFINEMENTS = 8


def _sag(tau: FloatArray, c: Chords, cables: Cables) -> FloatArray:
    """Sag length L0(tau) - chord (k, ..., m) of cables held by straight-cable tensions tau at
    the chords c: the inextensible closed form, shortened by the mean stretch."""
    expand = (slice(None),) + (None,) * (tau.ndim - 2) + (slice(None),)
    d, h, chord = c.d[expand], c.dz[expand], c.chord[expand]
    H = np.maximum(tau, 1e-300) * d / chord
    _, length = catenary.inextensible_given_horizontal(
        H, np.where(d > 0, d, 1e-300), h, cables.w[expand]
    )
    return length / (1.0 + tau * cables.inv_ea[expand]) - chord


def first_order_start(
    robot: Robot, cables: Cables, P: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(P, H, V) for the first Newton step, from the equilibrium linearised about P (k, 3).

    With straight-cable tensions tau (U tau = -W) and the sag sigma_i(tau_i) that tension gives
    each cable, the lengths are L0 = c(P + dP) + sigma with c(P + dP) ~ c(P) - U^T dP, so
    U^T dP = r + sigma(tau), r = c(P) - L0: solvable when r + sigma is orthogonal to the null
    space of U. For four cables, tau = tau_p + lambda n, and n . (r + sigma(tau_p + lambda n))
    falls strictly from +inf to -inf over the lambdas that keep every tension positive: its root,
    with the sag of a shallow cable for sigma, is bracketed on a grid and refined by regula falsi
    (Illinois). For other cable counts the least-norm tensions (unique for three cables) are
    taken, kept positive. dP then uses the catenary's sag for those tensions.
    """
    m = cables.L0.shape[1]
    c = chords(robot.anchors, P)
    tau, u, gram = least_norm_tensions(robot.wrench, c)
    residual = c.chord - cables.L0
    floor = 0.1 * (np.linalg.norm(robot.wrench) + rows_sum(cables.w * cables.L0)) / m
    if m == 4:
        tau = _compatible_tensions(u, tau, residual, c, cables)
    tau = np.where(np.isfinite(tau), np.maximum(tau, floor[:, None]), floor[:, None])
    move, _ = solve_symmetric3(gram, np.einsum("kij,kj->ki", u, residual + _sag(tau, c, cables)))
    length = np.sqrt(rows_sum(move * move))
    limit = MAX_MOVE * rows_min(c.chord)
    move *= np.where(np.isfinite(length), np.minimum(1.0, limit / np.maximum(length, 1e-300)), 0.0)[
        :, None
    ]
    P = P + move
    c = chords(robot.anchors, P)
    H = tau * c.d / c.chord
    # V from the (inextensible) catenary with that H through P: a cable's closure is most
    # sensitive to its direction (turning a taut cable about its anchor moves its end by L0 per
    # radian); its stretch hardly turns it.
    V, _ = catenary.inextensible_given_horizontal(H, np.where(c.d > 0, c.d, 1.0), c.dz, cables.w)
    V = np.where(np.isfinite(V), V, tau * c.dz / c.chord + cables.w * cables.L0)
    return P, H, V


def _null_vector4(u: FloatArray) -> FloatArray:
    """Unit null vectors (k, 4) of (k, 3, 4) matrices, by cofactors (3 x 3 determinants)."""
    null = cofactor_null_vector(np.moveaxis(u, 0, -1)).T
    return null / np.sqrt(rows_sum(null * null))[:, None]


def _compatible_tensions(
    u: FloatArray, tau_p: FloatArray, residual: FloatArray, c: Chords, cables: Cables
) -> FloatArray:
    """Four cables: the tensions tau_p + lambda n whose sags the lengths can take (see
    :func:`first_order_start`); tau_p where no lambda keeps every tension positive."""
    n = _null_vector4(u)
    with np.errstate(divide="ignore", invalid="ignore"):
        to_zero = -tau_p / n
    low = rows_max(np.where(n > 0, to_zero, -np.inf))
    high = rows_min(np.where(n < 0, to_zero, np.inf))
    usable = np.isfinite(low) & np.isfinite(high) & (low < high)
    if not np.any(usable):
        return tau_p
    rows = np.flatnonzero(usable)
    tp, nr, rr = tau_p[rows], n[rows], residual[rows]
    lo, width = low[rows], (high - low)[rows]
    # The sag of a shallow cable (the parabola): sigma = w^2 d^2 c / (24 tau^2) - c tau / EA.
    # It only places the root: the step dP below takes the catenary's own sag.
    chord = c.chord[rows]
    bending = (cables.w[rows] * c.d[rows]) ** 2 * chord / 24.0
    stretch = chord * cables.inv_ea[rows]

    def gap(lam: FloatArray) -> FloatArray:  # lam (k, J) -> n . (r + sigma) (k, J)
        tau = tp[:, None, :] + lam[..., None] * nr[:, None, :]
        sag = bending[:, None, :] / (tau * tau) - stretch[:, None, :] * tau
        return np.einsum("kjm,km->kj", sag + rr[:, None, :], nr)

    # Chebyshev nodes: dense near the ends, where one cable goes slack and sigma grows as 1/tau^2
    t = 0.5 * (1.0 - np.cos(np.pi * (np.arange(BRACKET_NODES) + 0.5) / BRACKET_NODES))
    lam = lo[:, None] + width[:, None] * t
    values = gap(lam)
    falls = (values[:, :-1] > 0) & (values[:, 1:] <= 0)
    found = rows_any(falls)
    j = np.argmax(falls, axis=1)
    r = np.arange(rows.size)
    a, b = lam[r, j], lam[r, j + 1]
    fa, fb = values[r, j], values[r, j + 1]
    side = np.zeros(rows.size)
    for _ in range(BRACKET_REFINEMENTS):
        x = b - fb * (b - a) / (fb - fa)
        fx = gap(x[:, None])[:, 0]
        right = fx <= 0  # the root is left of x: x replaces b
        fa = np.where(right & (side == 1), 0.5 * fa, fa)
        fb = np.where(~right & (side == -1), 0.5 * fb, fb)
        a, fa = np.where(right, a, x), np.where(right, fa, fx)
        b, fb = np.where(right, x, b), np.where(right, fx, fb)
        side = np.where(right, 1, -1)
    root = np.where(fb == fa, 0.5 * (a + b), b - fb * (b - a) / (fb - fa))
    tau = tau_p.copy()
    chosen = tp + root[:, None] * nr
    ok = found & np.isfinite(root) & rows_all(chosen > 0)
    tau[rows[ok]] = chosen[ok]
    return tau
