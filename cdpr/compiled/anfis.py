"""ANFIS inference of grid-partition systems, pose by pose: the compiled form of
:class:`cdpr.anfis.predictor.Predictor` for Gaussian and generalised-bell memberships.

Per pose and output: each input's membership weights (Gaussian: relative to the input's first
function, exp(t_0^2 - t_m^2) as the quadratic the predictor prepares; bell: the memberships
themselves), every rule's weight as their product, and the weighted mean of the rules' linear
consequents, divided once by the product of the per-input sums. The poses the reference hands
to :func:`cdpr.anfis.engine.evaluate` (a sum too large, or memberships that all underflow) are
flagged the same way, and the predictor evaluates them there too.
"""

from __future__ import annotations

import math

import numpy as np

from cdpr.compiled._jit import jit
from cdpr.types import FloatArray, IntArray


@jit
def _contract(
    X: FloatArray,
    p: int,
    weights: FloatArray,
    consequents: FloatArray,
    rules: IntArray,
    kk: int,
) -> float:
    """sum_r prod_j weights[j, r_j, kk] (C[kk, r, :d] . x + C[kk, r, d]) for pose p."""
    n_rules, d = rules.shape
    acc = 0.0
    for r in range(n_rules):
        strength = weights[0, rules[r, 0], kk]
        for j in range(1, d):
            strength *= weights[j, rules[r, j], kk]
        value = consequents[kk, r, d]
        for j in range(d):
            value += consequents[kk, r, j] * X[p, j]
        acc += strength * value
    return acc


@jit
def gauss_grid(
    X: FloatArray,
    centres: FloatArray,
    quadratic: FloatArray,
    counts: IntArray,
    consequents: FloatArray,
    rules: IntArray,
    limit: float,
) -> FloatArray:
    """Outputs (k, n), and in row k 1.0 for the poses to evaluate otherwise, of a Gaussian grid
    system:
    ``quadratic`` (d, 3, M - 1, k) the coefficients a, b, c of t_0^2 - t_m^2 in u = x - centre
    (M the largest count), ``limit`` the largest per-input sum the reference accepts."""
    n, d = X.shape
    k = consequents.shape[0]
    largest = 0
    for j in range(d):
        largest = max(largest, counts[j])
    weights = np.empty((d, largest, k))
    totals = np.empty(k)
    out = np.empty((k + 1, n))
    for p in range(n):
        out[k, p] = 0.0
        for kk in range(k):
            totals[kk] = 1.0
        for j in range(d):
            u = X[p, j] - centres[j]
            for kk in range(k):
                weights[j, 0, kk] = 1.0
                total = 0.0
                for m in range(1, counts[j]):
                    a = quadratic[j, 0, m - 1, kk]
                    b = quadratic[j, 1, m - 1, kk]
                    c = quadratic[j, 2, m - 1, kk]
                    e = math.exp((a * u + b) * u + c)
                    weights[j, m, kk] = e
                    total = e if m == 1 else total + e
                total += 1.0
                if not total < limit:
                    out[k, p] = 1.0
                totals[kk] *= total
        for kk in range(k):
            out[kk, p] = _contract(X, p, weights, consequents, rules, kk) / totals[kk]
    return out


@jit
def bell_grid(
    X: FloatArray,
    premise: FloatArray,
    counts: IntArray,
    consequents: FloatArray,
    rules: IntArray,
    underflow: float,
) -> FloatArray:
    """:func:`gauss_grid` for generalised bells 1 / (1 + |(x - c) / a|^(2 b)): ``premise``
    (d, M, k, 3) the (a, b, c) of each function, each input's memberships normalised by their
    sum (a pose whose sum is not above ``underflow`` is flagged)."""
    n, d = X.shape
    k = consequents.shape[0]
    largest = premise.shape[1]
    weights = np.empty((d, largest, k))
    out = np.empty((k + 1, n))
    for p in range(n):
        out[k, p] = 0.0
        for j in range(d):
            x = X[p, j]
            for kk in range(k):
                total = 0.0
                for m in range(counts[j]):
                    a = premise[j, m, kk, 0]
                    b = premise[j, m, kk, 1]
                    c = premise[j, m, kk, 2]
                    mu = 1.0 / (1.0 + abs((x - c) / a) ** (2.0 * b))
                    weights[j, m, kk] = mu
                    total = mu if m == 0 else total + mu
                if not total > underflow:
                    out[k, p] = 1.0
                for m in range(counts[j]):
                    weights[j, m, kk] /= total
        for kk in range(k):
            out[kk, p] = _contract(X, p, weights, consequents, rules, kk)
    return out


def warm() -> None:
    """Compile (or load) both kernels for the argument types the predictor passes."""
    X = np.zeros((1, 2))
    counts = np.array([2, 2], dtype=np.int64)
    rules = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=np.int64)
    consequents = np.zeros((1, 4, 3))
    gauss_grid(X, np.zeros(2), np.zeros((2, 3, 1, 1)), counts, consequents, rules, 1e300)
    bell_grid(X, np.ones((2, 2, 1, 3)), counts, consequents, rules, 1e-200)
