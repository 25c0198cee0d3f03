"""Bounded equilibrium problems: the engine behind tension distribution and coupled statics.

A :class:`BoundedProblem` is, for each of n poses,

    minimise   c . x            (ties broken by the quadratic below), or
    minimise   1/2 sum_i (a_i + b_i x_i)^2          when there is no linear cost,
    subject to A x = r,  lower <= x <= upper,

with A of shape (k, m). Where m = k + 1 (one degree of redundancy, the paper's 4 cables and 3 DOF)
the feasible set is a segment x = x_p + lambda n of the null-space line and every objective is
solved exactly and in closed form for all poses at once. Where m = k the solution is unique. Other
shapes are solved per pose with HiGHS: the LP through ``scipy.optimize.linprog`` and the QP
(the least-norm tie-break and the quadratic objectives) through ``highspy``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linprog

from cdpr.types import FloatArray

STATUS_OK = "ok"
STATUS_INFEASIBLE = "infeasible"
STATUS_INVALID = "invalid"
STATUS_NOT_CONVERGED = "not_converged"
STATUS_DTYPE = "<U13"

# Relative tolerances. Feasibility: a bound may be missed by this fraction of the upper limit
# (HiGHS's own primal tolerance is 1e-7 absolute). Ties: optima whose objective values differ by
# less than this fraction of the objective are the same optimum, and the least norm picks one.
FEASIBILITY_RTOL = 1e-9
TIE_RTOL = 1e-10
SINGULAR_RTOL = 1e-10


@dataclass(frozen=True)
class BoundedProblem:
    """Arrays for n problems with m unknowns and k equality constraints (see module docstring)."""

    matrix: FloatArray  # (n, k, m)
    rhs: FloatArray  # (n, k)
    lower: FloatArray  # (n, m)
    upper: FloatArray  # (n, m)
    linear_cost: FloatArray | None  # (n, m) or None
    quad_offset: FloatArray  # (n, m)
    quad_scale: FloatArray  # (n, m)
    tie_rtol: FloatArray | None = None  # (n,) relative width of a tie; default TIE_RTOL


def solve_bounded(problem: BoundedProblem, valid: np.ndarray) -> tuple[FloatArray, np.ndarray]:
    """Solve every problem of the batch.

    Returns
    -------
    x : (n, m) array, NaN where the status is not ``ok``
    status : (n,) str array of ``ok``, ``infeasible``, ``invalid``
    """
    n, k, m = problem.matrix.shape
    x = np.full((n, m), np.nan)
    status = np.where(valid, STATUS_OK, STATUS_INVALID).astype(STATUS_DTYPE)
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return x, status
    sub = problem if idx.size == n else _take(problem, idx)
    if m == k + 1:
        x_sub, status_sub = _solve_redundancy_one(sub)
    elif m == k:
        x_sub, status_sub = _solve_square(sub)
    else:
        x_sub, status_sub = _solve_per_pose(sub)
    if idx.size == n:
        return x_sub, status_sub
    x[idx] = x_sub
    status[idx] = status_sub
    return x, status


def _take(problem: BoundedProblem, idx: np.ndarray) -> BoundedProblem:
    return BoundedProblem(
        matrix=problem.matrix[idx],
        rhs=problem.rhs[idx],
        lower=problem.lower[idx],
        upper=problem.upper[idx],
        linear_cost=None if problem.linear_cost is None else problem.linear_cost[idx],
        quad_offset=problem.quad_offset[idx],
        quad_scale=problem.quad_scale[idx],
        tie_rtol=None if problem.tie_rtol is None else problem.tie_rtol[idx],
    )


def _feasibility_tolerance(upper: FloatArray, axis: int) -> FloatArray:
    """How far a bound may be missed: FEASIBILITY_RTOL of the largest finite upper limit."""
    finite = np.where(np.isfinite(upper), np.abs(upper), 0.0)
    return FEASIBILITY_RTOL * (1.0 + np.max(finite, axis=axis))


def _rows_last(array: FloatArray) -> FloatArray:
    """Move the pose axis last and make the array contiguous: (n, ...) -> (..., n).

    The redundancy-one solver works on whole rows of n numbers: for 4 cables, elementwise
    arithmetic on contiguous rows is several times faster than on (n, 4) arrays and their
    reductions over an axis of length 4.
    """
    return np.ascontiguousarray(np.moveaxis(array, 0, -1))


def _det3(c0: FloatArray, c1: FloatArray, c2: FloatArray) -> FloatArray:
    """Determinants of 3 x 3 matrices given as columns of shape (3, n)."""
    return (
        c0[0] * (c1[1] * c2[2] - c1[2] * c2[1])
        + c0[1] * (c1[2] * c2[0] - c1[0] * c2[2])
        + c0[2] * (c1[0] * c2[1] - c1[1] * c2[0])
    )


def _null_vector_rows(A: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Null vectors (4, n) of (3, 4, n) matrices by cofactors, and the full-rank mask (n,)."""
    c0, c1, c2, c3 = (A[:, j] for j in range(4))
    null = np.empty((4, A.shape[2]))
    null[0] = _det3(c1, c2, c3)
    null[1] = -_det3(c0, c2, c3)
    null[2] = _det3(c0, c1, c3)
    null[3] = -_det3(c0, c1, c2)
    # A minor is at most the product of three column norms: compare with the largest cubed.
    scale = np.max(np.sum(A * A, axis=0), axis=0) ** 1.5
    length = np.sqrt(np.sum(null * null, axis=0))
    full_rank = length > SINGULAR_RTOL * np.maximum(scale, np.finfo(float).tiny)
    null /= np.where(full_rank, length, 1.0)
    return null, full_rank


def null_vector_3x4(matrix: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Unit vector spanning the null space of each (3, 4) matrix of an (n, 3, 4) stack.

    Returns the (n, 4) vectors and an (n,) mask of matrices of full rank 3.
    """
    null, full_rank = _null_vector_rows(_rows_last(matrix))
    return null.T, full_rank


def _particular_rows(A: FloatArray, r: FloatArray, usable: np.ndarray) -> FloatArray:
    """Least-norm x (4, n) with A x = r for (3, 4, n) A of full row rank (where ``usable``).

    x = A^T (A A^T)^-1 r, the symmetric 3 x 3 system solved by its adjugate.
    """
    g00 = np.sum(A[0] * A[0], axis=0)
    g01 = np.sum(A[0] * A[1], axis=0)
    g02 = np.sum(A[0] * A[2], axis=0)
    g11 = np.sum(A[1] * A[1], axis=0)
    g12 = np.sum(A[1] * A[2], axis=0)
    g22 = np.sum(A[2] * A[2], axis=0)
    a00 = g11 * g22 - g12 * g12
    a01 = g02 * g12 - g01 * g22
    a02 = g01 * g12 - g02 * g11
    a11 = g00 * g22 - g02 * g02
    a12 = g01 * g02 - g00 * g12
    a22 = g00 * g11 - g01 * g01
    det = g00 * a00 + g01 * a01 + g02 * a02
    det = np.where(usable & (det != 0), det, 1.0)
    y0 = (a00 * r[0] + a01 * r[1] + a02 * r[2]) / det
    y1 = (a01 * r[0] + a11 * r[1] + a12 * r[2]) / det
    y2 = (a02 * r[0] + a12 * r[1] + a22 * r[2]) / det
    return A[0] * y0 + A[1] * y1 + A[2] * y2


def _solve_redundancy_one(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
    """Exact solution on the null-space segment, all poses at once, in rows-last layout."""
    return solve_redundancy_one_rows(
        _rows_last(problem.matrix),
        _rows_last(problem.rhs),
        _rows_last(problem.lower),
        _rows_last(problem.upper),
        linear_cost=None if problem.linear_cost is None else _rows_last(problem.linear_cost),
        quad_offset=_rows_last(problem.quad_offset),
        quad_scale=_rows_last(problem.quad_scale),
        tie_rtol=problem.tie_rtol,
    )


def solve_redundancy_one_rows(
    A: FloatArray,
    r: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    *,
    linear_cost: FloatArray | None,
    quad_offset: FloatArray | float,
    quad_scale: FloatArray | float,
    tie_rtol: FloatArray | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """The redundancy-one problem with the pose axis last: A (3, 4, n), r (3, n); the per-cable
    arrays (4, n) or anything that broadcasts to it, such as (4, 1) limits shared by all poses.

    Returns x (n, 4) and the statuses (n,).
    """
    null, full_rank = _null_vector_rows(A)
    particular = _particular_rows(A, r, full_rank)
    particular -= np.sum(particular * null, axis=0) * null

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # Interval of lambda with lower <= x_p + lambda n <= upper.
        tolerance = _feasibility_tolerance(upper, axis=0)
        moving = np.abs(null) > 1e-13
        safe_null = np.where(moving, null, 1.0)
        to_lower = (lower - particular) / safe_null
        to_upper = (upper - particular) / safe_null
        increasing = null > 0
        lam_lo = np.max(np.where(moving, np.where(increasing, to_lower, to_upper), -np.inf), axis=0)
        lam_hi = np.min(np.where(moving, np.where(increasing, to_upper, to_lower), np.inf), axis=0)
        # Cables the null-space line does not move must already be within their limits.
        fixed_ok = np.all(
            moving | ((particular >= lower - tolerance) & (particular <= upper + tolerance)), axis=0
        )
        feasible = full_rank & fixed_ok & (lam_lo <= lam_hi + tolerance)
        # A segment that misses by less than the tolerance collapses to its middle.
        crossed = lam_lo > lam_hi
        middle = 0.5 * (lam_lo + lam_hi)
        lam_lo = np.where(crossed, middle, lam_lo)
        lam_hi = np.where(crossed, middle, lam_hi)

        # Quadratic objective 1/2 sum (a + b (x_p + lambda n))^2: stationary point, clipped.
        bn = quad_scale * null
        residual = quad_offset + quad_scale * particular
        curvature = np.sum(bn * bn, axis=0)
        slope_q = np.sum(bn * residual, axis=0)
        lam_q = np.where(curvature > 0, -slope_q / np.where(curvature > 0, curvature, 1.0), 0.0)
        lam_q = np.clip(lam_q, lam_lo, lam_hi)

        if linear_cost is None:
            lam = lam_q
        else:
            cost = linear_cost
            slope = np.sum(cost * null, axis=0)
            span = lam_hi - lam_lo
            bounded = np.isfinite(span)
            reach = np.where(bounded, np.maximum(np.abs(lam_lo), np.abs(lam_hi)), 0.0)
            objective = np.abs(np.sum(cost * particular, axis=0)) + np.sum(
                np.abs(cost * null), axis=0
            ) * reach
            tie_width = TIE_RTOL if tie_rtol is None else tie_rtol
            tie = bounded & (np.abs(slope) * span <= tie_width * (1.0 + objective))
            end = np.where(slope > 0, lam_lo, lam_hi)
            # An end at infinity (a linearised limit that does not bound H): no vertex to take;
            # the least-norm point of the segment is the step.
            lam = np.where(tie | ~np.isfinite(end), lam_q, end)
        lam = np.where(feasible, lam, 0.0)

    return _finish(np.clip(particular + lam * null, lower, upper).T, feasible, full_rank)


def _finish(x: FloatArray, feasible: np.ndarray, full_rank: np.ndarray,
            ) -> tuple[FloatArray, np.ndarray]:
    """NaN rows and statuses for the poses that are not feasible."""
    x = np.ascontiguousarray(x)
    x[~feasible] = np.nan
    status = np.full(x.shape[0], STATUS_OK, dtype=STATUS_DTYPE)
    status[~feasible] = STATUS_INFEASIBLE
    status[~full_rank] = STATUS_INVALID
    return x, status


def full_rank_rows(matrix: FloatArray) -> np.ndarray:
    """(n,) bool: which (k, m) matrices of an (n, k, m) stack have full row rank."""
    singular_values = np.linalg.svd(matrix, compute_uv=False)
    return np.asarray(singular_values[:, -1] > SINGULAR_RTOL * singular_values[:, 0])


def _solve_square(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
    matrix = problem.matrix
    k = matrix.shape[1]
    full_rank = full_rank_rows(matrix)
    safe = np.where(full_rank[:, None, None], matrix, np.eye(k))
    x = np.linalg.solve(safe, problem.rhs[..., None])[..., 0]
    tolerance = _feasibility_tolerance(problem.upper, axis=1)
    feasible = full_rank & np.all(
        (x >= problem.lower - tolerance[:, None]) & (x <= problem.upper + tolerance[:, None]),
        axis=1,
    )
    return _finish(np.clip(x, problem.lower, problem.upper), feasible, full_rank)


def _solve_per_pose(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
    matrix = problem.matrix
    n, _, m = matrix.shape
    x = np.full((n, m), np.nan)
    status = np.full(n, STATUS_OK, dtype=STATUS_DTYPE)
    if m < matrix.shape[1]:
        status[:] = STATUS_INFEASIBLE
        return x, status
    full_rank = full_rank_rows(matrix)
    status[~full_rank] = STATUS_INVALID
    for p in np.flatnonzero(full_rank):
        qp = _QP(
            hessian_diagonal=problem.quad_scale[p] ** 2,
            gradient=problem.quad_offset[p] * problem.quad_scale[p],
            matrix=matrix[p],
            rhs=problem.rhs[p],
            lower=problem.lower[p],
            upper=problem.upper[p],
        )
        if problem.linear_cost is None:
            solution = _solve_qp(qp)
            if solution is None:
                status[p] = STATUS_INFEASIBLE
            else:
                x[p] = np.clip(solution, qp.lower, qp.upper)
            continue
        cost = problem.linear_cost[p]
        bounds = np.stack([qp.lower, qp.upper], axis=1)
        lp = linprog(cost, A_eq=qp.matrix, b_eq=qp.rhs, bounds=bounds, method="highs")
        if lp.status != 0:
            status[p] = STATUS_INFEASIBLE
            continue
        optimum = float(lp.fun)
        scale = 1.0 + abs(optimum)
        tie_rtol = TIE_RTOL if problem.tie_rtol is None else float(problem.tie_rtol[p])
        best = np.clip(np.asarray(lp.x, dtype=np.float64), qp.lower, qp.upper)
        # Least norm on the optimal face. A cable whose reduced cost would raise the objective by
        # more than the tie width over its whole range is fixed at its bound (the face of the
        # ties, as for four cables); the others are free for the norm.
        width = np.maximum(qp.upper - qp.lower, np.finfo(float).tiny)
        threshold = tie_rtol * scale / width
        at_lower = np.asarray(lp.lower.marginals) > threshold
        at_upper = -np.asarray(lp.upper.marginals) > threshold
        face = replace(qp, lower=np.where(at_upper, qp.upper, qp.lower),
                       upper=np.where(at_lower, qp.lower, qp.upper))
        solution = _solve_qp(face)
        if solution is not None and float(cost @ solution) <= optimum + 10 * tie_rtol * scale:
            best = np.clip(solution, qp.lower, qp.upper)
        x[p] = best
    return x, status


@dataclass(frozen=True)
class _QP:
    """min 1/2 x' diag(h) x + g' x  s.t.  A x = r, lower <= x <= upper (one pose)."""

    hessian_diagonal: FloatArray
    gradient: FloatArray
    matrix: FloatArray
    rhs: FloatArray
    lower: FloatArray
    upper: FloatArray

    @property
    def scale(self) -> float:
        """The size of the tensions: the largest finite limit or load, at least 1."""
        finite = self.upper[np.isfinite(self.upper)]
        return float(max(1.0, np.max(np.abs(finite), initial=0.0), np.max(np.abs(self.rhs))))


def _solve_qp(qp: _QP) -> FloatArray | None:
    """The QP by HiGHS, on the problem scaled to unit tensions (it reports solve errors on
    badly scaled data), or, where it fails, by SLSQP from a feasible point found by HiGHS's LP;
    then polished exactly. None where no feasible point exists."""
    scale = qp.scale
    scaled = _highs_qp(replace(qp, gradient=qp.gradient / scale, rhs=qp.rhs / scale,
                               lower=qp.lower / scale, upper=qp.upper / scale))
    x = scaled * scale if scaled is not None else _slsqp_qp(qp)
    return None if x is None else _polish(x, qp)


def _polish(x: FloatArray, qp: _QP) -> FloatArray:
    """Solve the equality-constrained QP exactly with the bounds active at x held fixed."""
    scale = qp.scale
    tolerance = 1e-7 * scale
    at_lower = x <= qp.lower + tolerance
    at_upper = (x >= qp.upper - tolerance) & ~at_lower
    fixed = at_lower | at_upper
    values = np.where(at_lower, qp.lower, qp.upper)
    free = ~fixed
    k, n_free = qp.matrix.shape[0], int(free.sum())
    if n_free == 0:
        return x
    kkt = np.zeros((n_free + k, n_free + k))
    kkt[:n_free, :n_free] = np.diag(qp.hessian_diagonal[free])
    kkt[:n_free, n_free:] = qp.matrix[:, free].T
    kkt[n_free:, :n_free] = qp.matrix[:, free]
    rhs_kkt = np.concatenate([-qp.gradient[free], qp.rhs - qp.matrix[:, fixed] @ values[fixed]])
    try:
        solution = np.linalg.lstsq(kkt, rhs_kkt, rcond=None)[0]
    except np.linalg.LinAlgError:
        return x
    polished = np.where(fixed, values, 0.0)
    polished[free] = solution[:n_free]
    inside = np.all(polished >= qp.lower - tolerance) and np.all(polished <= qp.upper + tolerance)
    balanced = np.max(np.abs(qp.matrix @ polished - qp.rhs)) <= 1e-9 * scale
    return polished if inside and balanced else x


def _slsqp_qp(qp: _QP) -> FloatArray | None:
    """SLSQP from a feasible point of HiGHS's LP; None where the LP finds none."""
    from scipy.optimize import minimize

    bounds = np.stack([qp.lower, qp.upper], axis=1)
    feasible = linprog(np.zeros_like(qp.gradient), A_eq=qp.matrix, b_eq=qp.rhs, bounds=bounds,
                       method="highs")
    if feasible.status != 0:
        return None
    result = minimize(
        lambda v: 0.5 * v @ (qp.hessian_diagonal * v) + qp.gradient @ v,
        np.asarray(feasible.x, dtype=np.float64),
        jac=lambda v: qp.hessian_diagonal * v + qp.gradient,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "eq", "fun": lambda v: qp.matrix @ v - qp.rhs,
                      "jac": lambda v: qp.matrix}],
        options={"ftol": 1e-15, "maxiter": 500},
    )
    return np.clip(np.asarray(result.x, dtype=np.float64), qp.lower, qp.upper)


def _highs_qp(qp: _QP) -> FloatArray | None:
    """The QP by HiGHS's active-set QP solver; None unless HiGHS reports it optimal."""
    import highspy  # imported here: only the general-m path needs it

    k, m = qp.matrix.shape
    lp = highspy.HighsLp()
    lp.num_col_ = m
    lp.num_row_ = k
    lp.col_cost_ = np.asarray(qp.gradient, dtype=np.float64)
    lp.col_lower_ = np.asarray(qp.lower, dtype=np.float64)
    lp.col_upper_ = np.asarray(qp.upper, dtype=np.float64)
    lp.row_lower_ = np.asarray(qp.rhs, dtype=np.float64)
    lp.row_upper_ = np.asarray(qp.rhs, dtype=np.float64)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, qp.matrix.size + 1, k, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(k, dtype=np.int32), m)
    lp.a_matrix_.value_ = np.ascontiguousarray(qp.matrix.T).ravel()
    hessian = highspy.HighsHessian()
    hessian.dim_ = m
    hessian.format_ = highspy.HessianFormat.kTriangular
    hessian.start_ = np.arange(m + 1, dtype=np.int32)
    hessian.index_ = np.arange(m, dtype=np.int32)
    hessian.value_ = np.asarray(qp.hessian_diagonal, dtype=np.float64)
    model = highspy.HighsModel()
    model.lp_ = lp
    model.hessian_ = hessian
    solver = highspy.Highs()
    solver.setOptionValue("output_flag", False)
    solver.passModel(model)
    solver.run()
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.array(solver.getSolution().col_value, dtype=np.float64)
