"""The bounded problem's data, statuses and tolerances, and the square case (m = k).

See :mod:`cdpr.bounded` for the problem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr.status import STATUS_DTYPE, STATUS_INFEASIBLE, STATUS_INVALID, STATUS_OK
from cdpr.types import FloatArray

# Relative tolerances. Feasibility: a bound may be missed by this fraction of the upper limit
# (HiGHS's own primal tolerance is 1e-7 absolute). Ties: optima whose objective values differ by
# less than this fraction of the objective are the same optimum, and the least norm picks one.
FEASIBILITY_RTOL = 1e-9
TIE_RTOL = 1e-10
SINGULAR_RTOL = 1e-10


@dataclass(frozen=True)
class BoundedProblem:
    """Arrays for n problems with m unknowns and k equality constraints (:mod:`cdpr.bounded`)."""

    matrix: FloatArray  # (n, k, m)
    rhs: FloatArray  # (n, k)
    lower: FloatArray  # (n, m)
    upper: FloatArray  # (n, m)
    linear_cost: FloatArray | None  # (n, m) or None
    quad_offset: FloatArray  # (n, m)
    quad_scale: FloatArray  # (n, m)
    tie_rtol: FloatArray | None = None  # (n,) relative width of a tie; default TIE_RTOL

    def take(self, idx: np.ndarray) -> BoundedProblem:
        """The problems ``idx``."""
        return BoundedProblem(
            matrix=self.matrix[idx],
            rhs=self.rhs[idx],
            lower=self.lower[idx],
            upper=self.upper[idx],
            linear_cost=None if self.linear_cost is None else self.linear_cost[idx],
            quad_offset=self.quad_offset[idx],
            quad_scale=self.quad_scale[idx],
            tie_rtol=None if self.tie_rtol is None else self.tie_rtol[idx],
        )


def feasibility_tolerance(upper: FloatArray, axis: int) -> FloatArray:
    """How far a bound may be missed: FEASIBILITY_RTOL of the largest finite upper limit."""
    finite = np.where(np.isfinite(upper), np.abs(upper), 0.0)
    return FEASIBILITY_RTOL * (1.0 + np.max(finite, axis=axis))


def with_statuses(
    x: FloatArray,
    feasible: np.ndarray,
    full_rank: np.ndarray,
) -> tuple[FloatArray, np.ndarray]:
    """NaN rows and statuses for the poses that are not feasible."""
    x = np.ascontiguousarray(x)
    x[~feasible] = np.nan
    status = np.full(x.shape[0], STATUS_OK, dtype=STATUS_DTYPE)
    status[~feasible] = STATUS_INFEASIBLE
    status[~full_rank] = STATUS_INVALID
    return x, status


def full_rank_rows(matrix: FloatArray) -> np.ndarray:
    """(n,) bool: which (k, m) matrices of an (n, k, m) stack have full row rank.

    A matrix with a non-finite entry, or whose SVD does not converge, is False: it fails its
    own pose only, never the whole stack (numpy raises for the stack otherwise).
    """
    finite = np.all(np.isfinite(matrix), axis=(1, 2))
    full_rank = np.zeros(matrix.shape[0], dtype=bool)
    rows = np.flatnonzero(finite)
    if rows.size == 0:
        return full_rank
    try:
        singular_values = np.linalg.svd(matrix[rows], compute_uv=False)
    except np.linalg.LinAlgError:
        # Finite but too large for LAPACK (an overflow inside the SVD): one matrix at a time.
        for p in rows:
            try:
                values = np.linalg.svd(matrix[p], compute_uv=False)
            except np.linalg.LinAlgError:
                continue
            full_rank[p] = values[-1] > SINGULAR_RTOL * values[0]
        return full_rank
    full_rank[rows] = singular_values[:, -1] > SINGULAR_RTOL * singular_values[:, 0]
    return full_rank


def solve_square(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
    matrix = problem.matrix
    k = matrix.shape[1]
    full_rank = full_rank_rows(matrix)
    safe = np.where(full_rank[:, None, None], matrix, np.eye(k))
    x = np.linalg.solve(safe, problem.rhs[..., None])[..., 0]
    tolerance = feasibility_tolerance(problem.upper, axis=1)
    feasible = full_rank & np.all(
        (x >= problem.lower - tolerance[:, None]) & (x <= problem.upper + tolerance[:, None]),
        axis=1,
    )
    return with_statuses(np.clip(x, problem.lower, problem.upper), feasible, full_rank)
