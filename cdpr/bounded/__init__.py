"""The bounded LP/QP solvers: the engine behind tension distribution and coupled statics.

A :class:`BoundedProblem` is, for each of n poses,

    minimise   c . x            (ties broken by the quadratic below), or
    minimise   1/2 sum_i (a_i + b_i x_i)^2          when there is no linear cost,
    subject to A x = r,  lower <= x <= upper,

with A of shape (k, m). Where m = k + 1 (one degree of redundancy, the paper's 4 cables and 3 DOF)
the feasible set is a segment x = x_p + lambda n of the null-space line and every objective is
solved exactly and in closed form for all poses at once. For other k, one or two degrees of
redundancy (a rigid platform's 6 x 7 or 6 x 8) are solved exactly for all poses at once by
enumerating the candidate optima in the null space (:mod:`cdpr.bounded.vertices`). Where m = k
the solution is unique. Other shapes are solved per pose with HiGHS: the LP through
``scipy.optimize.linprog`` and the QP (the least-norm tie-break and the quadratic objectives)
through ``highspy``.

Pott's improved closed form (:func:`closed_form`), the straight model's ``closed_form`` method,
and :func:`slsqp`, the one SLSQP call of the core, live here too: every bounded solver has this
one home (:mod:`cdpr.tension` and :mod:`cdpr.coupled` only build the problems).
"""

from __future__ import annotations

import numpy as np

from cdpr.bounded.closed_form import closed_form
from cdpr.bounded.per_pose import slsqp, solve_per_pose
from cdpr.bounded.problem import (
    FEASIBILITY_RTOL,
    SINGULAR_RTOL,
    TIE_RTOL,
    BoundedProblem,
    full_rank_rows,
    solve_square,
)
from cdpr.bounded.segment import null_vector_3x4, solve_redundancy_one, solve_redundancy_one_rows
from cdpr.bounded.vertices import MAX_REDUNDANCY, solve_small_redundancy
from cdpr.status import STATUS_DTYPE, STATUS_INVALID, STATUS_OK
from cdpr.types import FloatArray

__all__ = [
    "FEASIBILITY_RTOL",
    "SINGULAR_RTOL",
    "TIE_RTOL",
    "BoundedProblem",
    "closed_form",
    "full_rank_rows",
    "null_vector_3x4",
    "slsqp",
    "solve_bounded",
    "solve_redundancy_one_rows",
]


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
    sub = problem if idx.size == n else problem.take(idx)
    if m == k + 1 and k == 3:
        x_sub, status_sub = solve_redundancy_one(sub)
    elif k < m <= k + MAX_REDUNDANCY:
        x_sub, status_sub = solve_small_redundancy(sub)
    elif m == k:
        x_sub, status_sub = solve_square(sub)
    else:
        x_sub, status_sub = solve_per_pose(sub)
    if idx.size == n:
        return x_sub, status_sub
    x[idx] = x_sub
    status[idx] = status_sub
    return x, status
