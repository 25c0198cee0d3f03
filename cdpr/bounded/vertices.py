"""Redundancy one or two (m = k + 1 or k + 2) for any k, exact and vectorised over poses.

The solutions of A x = r are x = x_p + N lambda, with N (m, q) an orthonormal basis of the null
space of A (q = m - k) and x_p the least-norm solution, both from a Householder QR of A^T
written over the pose axis (LAPACK's batched QR or SVD cost several times more for n small
matrices). In lambda the bounds are 2m half-lines (q = 1) or half-planes (q = 2), and every
objective of :class:`~cdpr.bounded.BoundedProblem` attains its optimum at one of a few candidate
points: a vertex (q = 1: a bound; q = 2: two bounds met), the quadratic's stationary point on a
bound's line (q = 2), or its unconstrained stationary point. The solver evaluates all of them
and keeps the best feasible one: the least linear cost, ties (within ``tie_rtol``) broken by the
least quadratic, or the least quadratic. That is the exact optimum wherever the feasible set is
pointed and the linear cost is bounded below on it, which finite lower bounds and non-negative
costs guarantee; other problems go to the per-pose solver.

The platform's 6 x 8 wrench matrices (CoGiRo) are the case this serves; for the point mass's
3 x 4 the closed forms of :mod:`cdpr.bounded.segment` are faster and are used instead.
"""

from __future__ import annotations

import numpy as np

from cdpr.bounded.per_pose import solve_per_pose
from cdpr.bounded.problem import (
    SINGULAR_RTOL,
    STATUS_DTYPE,
    STATUS_INVALID,
    TIE_RTOL,
    BoundedProblem,
    feasibility_tolerance,
    with_statuses,
)
from cdpr.types import FloatArray

MAX_REDUNDANCY = 2
# Poses per block: the candidates' (C, m, n) arrays stay within a few tens of MB.
BLOCK = 2048


def _rows_last(array: FloatArray) -> FloatArray:
    return np.ascontiguousarray(np.moveaxis(array, 0, -1))


def null_space_rows(A: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Least-norm solution and orthonormal null-space basis of (k, m, n) systems A x = r.

    Returns x_p (m, n), N (m, m - k, n) and the full-row-rank mask (n,): a Householder QR of
    A^T = Q R, N the last m - k columns of Q and x_p = Q_1 R^-T r (forward substitution).
    """
    k, m, n = A.shape
    work = np.ascontiguousarray(np.swapaxes(A, 0, 1))  # A^T, (m, k, n)
    Q = np.broadcast_to(np.eye(m)[:, :, None], (m, m, n)).copy()
    scale = np.sqrt(np.sum(A * A, axis=(0, 1)))
    for j in range(k):
        column = work[j:, j]
        norm = np.sqrt(np.sum(column * column, axis=0))
        alpha = -np.where(column[0] < 0, -1.0, 1.0) * norm
        v = column.copy()
        v[0] -= alpha
        length = np.sqrt(np.sum(v * v, axis=0))
        v /= np.where(length > 0, length, 1.0)
        work[j:, j:] -= 2.0 * v[:, None] * np.sum(v[:, None] * work[j:, j:], axis=0)[None]
        Q[:, j:] -= 2.0 * np.sum(Q[:, j:] * v[None], axis=1)[:, None] * v[None]
    diagonal = np.abs(np.stack([work[j, j] for j in range(k)]))
    full_rank = np.isfinite(scale) & (
        np.min(diagonal, axis=0) > SINGULAR_RTOL * np.maximum(scale, np.finfo(float).tiny)
    )
    y = np.empty((k, n))
    for j in range(k):
        known = np.sum(work[:j, j] * y[:j], axis=0) if j else 0.0
        y[j] = (r[j] - known) / np.where(full_rank, work[j, j], 1.0)
    particular = np.sum(Q[:, :k] * y[None], axis=1)
    return particular, Q[:, k:], full_rank


def _stationary(gram: FloatArray, gradient: FloatArray) -> FloatArray:
    """The quadratic's unconstrained minimum -G^-1 g, (q, n); NaN where G is singular."""
    tiny = np.finfo(float).tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        if gram.shape[0] == 1:
            return -gradient / np.where(gram[0] > tiny, gram[0], np.nan)
        det = gram[0, 0] * gram[1, 1] - gram[0, 1] * gram[1, 0]
        det = np.where(det > tiny, det, np.nan)
        return np.stack(
            [
                -(gram[1, 1] * gradient[0] - gram[0, 1] * gradient[1]) / det,
                -(gram[0, 0] * gradient[1] - gram[1, 0] * gradient[0]) / det,
            ]
        )


def _candidates(
    null: FloatArray, offsets: FloatArray, gram: FloatArray, gradient: FloatArray
) -> FloatArray:
    """Candidate points lambda (C, q, n) in the null-space coordinates.

    ``offsets`` (m, 2, n): the bounds' right-hand sides (lower - x_p, upper - x_p) of the
    constraints N_i . lambda >= / <= offset; the quadratic is 1/2 l' G l + g' l + const.
    """
    m, q, n = null.shape
    tiny = np.finfo(float).tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        if q == 1:
            ends = offsets / null[:, 0, None]  # (m, 2, n)
            ends = np.where(np.abs(null[:, 0, None]) > 1e-13, ends, np.nan).reshape(2 * m, n)
            return np.concatenate([ends, _stationary(gram, gradient)])[:, None, :]
        # Vertices: two bounds of two different cables met.
        first, second = np.triu_indices(m, 1)
        side_a = np.repeat([0, 0, 1, 1], first.size)
        side_b = np.repeat([0, 1, 0, 1], first.size)
        first, second = np.tile(first, 4), np.tile(second, 4)
        na, nb = null[first], null[second]  # (P, 2, n)
        ba, bb = offsets[first, side_a], offsets[second, side_b]
        det = na[:, 0] * nb[:, 1] - na[:, 1] * nb[:, 0]
        det = np.where(np.abs(det) > 1e-13, det, np.nan)
        vertices = np.stack(
            [(nb[:, 1] * ba - na[:, 1] * bb) / det, (na[:, 0] * bb - nb[:, 0] * ba) / det], axis=1
        )
        # The quadratic's minimum on each bound's line N_i . lambda = offset.
        normal = np.repeat(null[:, None], 2, axis=1).reshape(2 * m, 2, n)
        level = offsets.reshape(2 * m, n)
        square = np.sum(normal * normal, axis=1)
        foot = normal * (level / np.where(square > 1e-26, square, np.nan))[:, None]
        along = np.stack([-normal[:, 1], normal[:, 0]], axis=1)
        g_foot = gradient[None] + np.einsum("abn,cbn->can", gram, foot)
        curvature = np.einsum("can,abn,cbn->cn", along, gram, along)
        t = -np.sum(along * g_foot, axis=1) / np.where(curvature > tiny, curvature, np.nan)
        on_lines = foot + t[:, None] * along
        return np.concatenate([vertices, on_lines, _stationary(gram, gradient)[None]])


def _enumerate(
    columns: np.ndarray,
    particular: FloatArray,
    null: FloatArray,
    arrays: dict[str, FloatArray],
    tie_rtol: FloatArray | float,
) -> tuple[FloatArray, np.ndarray]:
    """Every candidate of the poses ``columns``: the best feasible point (m, c) and whether
    one was found (c,)."""
    p, N = particular[:, columns], null[..., columns]
    lower, upper = arrays["lower"][:, columns], arrays["upper"][:, columns]
    a, b = arrays["quad_offset"][:, columns], arrays["quad_scale"][:, columns]
    residual = a + b * p
    scaled = b[:, None] * N  # (m, q, c)
    gram = np.einsum("man,mbn->abn", scaled, scaled)
    gradient = np.einsum("man,mn->an", scaled, residual)
    offsets = np.stack([lower - p, upper - p], axis=1)
    lam = _candidates(N, offsets, gram, gradient)  # (C, q, c)
    x = p[None] + np.einsum("cqn,mqn->cmn", lam, N)
    tolerance = feasibility_tolerance(upper, axis=0)
    with np.errstate(invalid="ignore"):
        feasible = np.all((x >= lower - tolerance) & (x <= upper + tolerance), axis=1)
    quadratic = 0.5 * np.sum((a + b * x) ** 2, axis=1)  # (C, c)
    score = np.where(feasible, quadratic, np.inf)
    if "linear_cost" in arrays:
        cost = np.sum(arrays["linear_cost"][:, columns] * x, axis=1)
        best = np.min(np.where(feasible, cost, np.inf), axis=0)
        width = tie_rtol if np.isscalar(tie_rtol) else np.asarray(tie_rtol)[columns]
        score = np.where(
            feasible & (cost <= best + width * (1.0 + np.abs(best))), quadratic, np.inf
        )
    chosen = np.argmin(score, axis=0)
    index = np.arange(x.shape[2])
    return x[chosen, :, index].T, np.isfinite(score[chosen, index])


def _feasible(x: FloatArray, lower: FloatArray, upper: FloatArray) -> np.ndarray:
    tolerance = feasibility_tolerance(upper, axis=0)
    with np.errstate(invalid="ignore"):
        return np.all((x >= lower - tolerance) & (x <= upper + tolerance), axis=0)


def _least_cost_vertex(
    particular: FloatArray, null: FloatArray, arrays: dict[str, FloatArray], tie_rtol: float
) -> tuple[FloatArray, np.ndarray]:
    """The linear problem's optimum by its dual, q = 2: (m, n) and where it is sure (n,).

    In lambda cable i's bounds are the half-planes -N_i . lambda <= x_p,i - lower_i and
    N_i . lambda <= upper_i - x_p,i, and the cost is c~ = N^T c. A vertex where a bound of
    cable i and one of cable k meet is dual feasible when -c~ lies in the cone of their
    normals: the multipliers are C_k / (s_i D_ik) and -C_i / (s_k D_ik) with D_ik = N_i x N_k,
    C_i = N_i x c~ and s = +1 for an upper bound, -1 for a lower, so of the four vertices of
    each pair of cables only the one with both signs right can be. The dual basis of greatest
    value is the optimum and its vertex the primal optimum: one number per pair of cables
    instead of a feasibility test of every vertex. Sure where that vertex is feasible and
    neither edge through it is nearly level (a tie, left to the full enumeration).
    """
    lower, upper, cost = arrays["lower"], arrays["upper"], arrays["linear_cost"]
    m, _, n = null.shape
    reduced = np.einsum("mqn,mn->qn", null, cost)
    cross = null[:, 0] * reduced[1] - null[:, 1] * reduced[0]  # C_i, (m, n)
    room_up, room_down = upper - particular, particular - lower
    first, second = np.triu_indices(m, 1)
    index = np.arange(n)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        det = null[first, 0] * null[second, 1] - null[first, 1] * null[second, 0]
        det = np.where(np.abs(det) > 1e-13, det, np.nan)
        mu_first = cross[second] / det  # s_i times the multiplier of cable i's bound
        mu_second = -cross[first] / det
        up_first, up_second = mu_first > 0, mu_second > 0
        level_first = np.where(up_first, room_up[first], room_down[first])
        level_second = np.where(up_second, room_up[second], room_down[second])
        value = -(np.abs(mu_first) * level_first + np.abs(mu_second) * level_second)
        best = np.argmax(np.where(np.isfinite(value), value, -np.inf), axis=0)
        i, k = first[best], second[best]
        bound_i = np.where(up_first[best, index], upper[i, index], lower[i, index])
        bound_k = np.where(up_second[best, index], upper[k, index], lower[k, index])
        rhs_i, rhs_k = bound_i - particular[i, index], bound_k - particular[k, index]
        n_i, n_k = null[i, :, index].T, null[k, :, index].T  # (2, n)
        d = det[best, index]
        lam = np.stack(
            [(n_k[1] * rhs_i - n_i[1] * rhs_k) / d, (n_i[0] * rhs_k - n_k[0] * rhs_i) / d]
        )
        x = particular + np.einsum("mqn,qn->mn", null, lam)
        # How much the cost changes along each of the two edges, over the largest range.
        along = np.minimum(np.abs(mu_first[best, index]), np.abs(mu_second[best, index])) * np.abs(
            d
        )
        finite = np.where(np.isfinite(upper - lower), upper - lower, -np.inf)
        reach = np.sqrt(m) * np.max(finite, axis=0)
        objective = np.abs(np.sum(cost * x, axis=0))
        flat = along * reach <= 1e3 * tie_rtol * (1.0 + objective)
        sure = np.isfinite(value[best, index]) & np.isfinite(reach) & ~flat
        sure &= _feasible(x, lower, upper)
    return x, sure


def _solve_block(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
    names = ["lower", "upper", "quad_offset", "quad_scale"]
    if problem.linear_cost is not None:
        names.append("linear_cost")
    arrays = {name: _rows_last(getattr(problem, name)) for name in names}
    A = _rows_last(problem.matrix)
    particular, null, full_rank = null_space_rows(A, _rows_last(problem.rhs))
    n = A.shape[2]
    x = np.full((A.shape[1], n), np.nan)
    found = np.zeros(n, dtype=bool)
    # Fast paths, exact where they apply: the linear problem's optimal vertex by its dual
    # (two degrees of redundancy, no tie), or the quadratic's unconstrained minimum.
    if "linear_cost" in arrays and null.shape[1] == 2 and problem.tie_rtol is None:
        x, found = _least_cost_vertex(particular, null, arrays, TIE_RTOL)
    elif "linear_cost" not in arrays:
        a, b = arrays["quad_offset"], arrays["quad_scale"]
        scaled = b[:, None] * null
        gram = np.einsum("man,mbn->abn", scaled, scaled)
        gradient = np.einsum("man,mn->an", scaled, a + b * particular)
        lam = _stationary(gram, gradient)
        x = particular + np.einsum("mqn,qn->mn", null, lam)
        found = np.all(np.isfinite(x), axis=0) & _feasible(x, arrays["lower"], arrays["upper"])
    rest = np.flatnonzero(~found & full_rank)
    if rest.size:
        tie_rtol = TIE_RTOL if problem.tie_rtol is None else problem.tie_rtol
        x[:, rest], found[rest] = _enumerate(rest, particular, null, arrays, tie_rtol)
    solution = np.clip(x.T, problem.lower, problem.upper)
    return with_statuses(solution, found & full_rank, full_rank)


def solve_small_redundancy(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
    """Every problem of the batch, m - k in (1, 2): x (n, m) NaN where not ``ok``, status (n,)."""
    n, _, m = problem.matrix.shape
    x = np.full((n, m), np.nan)
    status = np.full(n, STATUS_INVALID, dtype=STATUS_DTYPE)
    finite = np.all(np.isfinite(problem.matrix), axis=(1, 2)) & np.all(
        np.isfinite(problem.rhs), axis=1
    )
    # An unbounded side or a negative cost may leave the optimum at no candidate: per pose.
    bounded = np.all(np.isfinite(problem.lower), axis=1)
    if problem.linear_cost is not None:
        bounded &= np.all(problem.linear_cost >= 0, axis=1) | np.all(
            np.isfinite(problem.upper), axis=1
        )
    here = np.flatnonzero(finite & bounded)
    for start in range(0, here.size, BLOCK):
        rows = here[start : start + BLOCK]
        x[rows], status[rows] = _solve_block(problem.take(rows))
    elsewhere = np.flatnonzero(finite & ~bounded)
    if elsewhere.size:
        x[elsewhere], status[elsewhere] = solve_per_pose(problem.take(elsewhere))
    return x, status
