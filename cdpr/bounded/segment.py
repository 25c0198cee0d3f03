"""Redundancy one (m = k + 1, the paper's 4 cables and 3 DOF): the feasible set is a segment
x = x_p + lambda n of the null-space line, and every objective is solved exactly, in closed form,
for all poses at once."""

from __future__ import annotations

import numpy as np

from cdpr.bounded.problem import (
    SINGULAR_RTOL,
    TIE_RTOL,
    BoundedProblem,
    feasibility_tolerance,
    with_statuses,
)
from cdpr.linalg import SYMMETRIC3_ENTRIES, adjugate_symmetric3, cofactor_null_vector
from cdpr.types import FloatArray


def _rows_last(array: FloatArray) -> FloatArray:
    """Move the pose axis last and make the array contiguous: (n, ...) -> (..., n).

    The redundancy-one solver works on whole rows of n numbers: for 4 cables, elementwise
    arithmetic on contiguous rows is quicker than on (n, 4) arrays and their reductions over an
    axis of length 4.
    """
    return np.ascontiguousarray(np.moveaxis(array, 0, -1))


def _null_vector_rows(A: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Null vectors (4, n) of (3, 4, n) matrices by cofactors, and the full-rank mask (n,)."""
    null = cofactor_null_vector(A)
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
    gram = tuple(np.sum(A[i] * A[j], axis=0) for i, j in SYMMETRIC3_ENTRIES)
    (a00, a01, a02, a11, a12, a22), det = adjugate_symmetric3(gram)
    det = np.where(usable & (det != 0), det, 1.0)
    y0 = (a00 * r[0] + a01 * r[1] + a02 * r[2]) / det
    y1 = (a01 * r[0] + a11 * r[1] + a12 * r[2]) / det
    y2 = (a02 * r[0] + a12 * r[1] + a22 * r[2]) / det
    return A[0] * y0 + A[1] * y1 + A[2] * y2


def solve_redundancy_one(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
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
        tolerance = feasibility_tolerance(upper, axis=0)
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
            objective = (
                np.abs(np.sum(cost * particular, axis=0))
                + np.sum(np.abs(cost * null), axis=0) * reach
            )
            tie_width = TIE_RTOL if tie_rtol is None else tie_rtol
            tie = bounded & (np.abs(slope) * span <= tie_width * (1.0 + objective))
            end = np.where(slope > 0, lam_lo, lam_hi)
            # An end at infinity (a linearised limit that does not bound H): no vertex to take;
            # the least-norm point of the segment is the step.
            lam = np.where(tie | ~np.isfinite(end), lam_q, end)
        lam = np.where(feasible, lam, 0.0)

    return with_statuses(np.clip(particular + lam * null, lower, upper).T, feasible, full_rank)
