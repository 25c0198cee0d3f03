"""Other shapes (m > k + 1, or fewer cables than DOF), one pose at a time: the LP by HiGHS
(``scipy.optimize.linprog``), the QP (the least-norm tie-break and the quadratic objectives) by
HiGHS's QP solver (``highspy``), SLSQP where HiGHS fails. :func:`slsqp` is the one SLSQP call of
the core (the coupled statics' fallback uses it too)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import OptimizeResult, linprog, minimize

from cdpr.bounded.problem import TIE_RTOL, BoundedProblem, full_rank_rows
from cdpr.cancel import checkpoint, time_left
from cdpr.status import (
    STATUS_DTYPE,
    STATUS_INFEASIBLE,
    STATUS_INVALID,
    STATUS_NOT_CONVERGED,
    STATUS_OK,
)
from cdpr.types import FloatArray

Function = Callable[[FloatArray], Any]

# HiGHS runs without checkpoints: each call is bounded by cdpr.cancel.time_left() (the
# caller's deadline, at most SOLVER_CALL_SECONDS) and its QP by an iteration limit: HiGHS's
# active-set QP cycles on some poses of many cables (seen at 21 and 32 cables: it never
# returns with its default limit of 2^31 - 1), where a solved QP takes at most a few dozen
# iterations (tests/reliability/test_stuck_compute.py holds such a case).
QP_ITERATION_LIMIT = 1000
_LIMIT_STATUS = 1  # linprog: an iteration or time limit was reached


def _highs_lp(cost: FloatArray, qp: _QP, bounds: FloatArray) -> OptimizeResult:
    """``linprog`` by HiGHS within :func:`cdpr.cancel.time_left`; raises
    :class:`~cdpr.cancel.Cancelled` if it stopped for the caller's deadline."""
    options = {"time_limit": time_left()}
    result = linprog(
        cost, A_eq=qp.matrix, b_eq=qp.rhs, bounds=bounds, method="highs", options=options
    )
    checkpoint()
    return result


def solve_per_pose(problem: BoundedProblem) -> tuple[FloatArray, np.ndarray]:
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
        checkpoint()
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
        lp = _highs_lp(cost, qp, bounds)
        if lp.status != 0:
            status[p] = STATUS_NOT_CONVERGED if lp.status == _LIMIT_STATUS else STATUS_INFEASIBLE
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
        face = replace(
            qp,
            lower=np.where(at_upper, qp.upper, qp.lower),
            upper=np.where(at_lower, qp.lower, qp.upper),
        )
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
    scaled = _highs_qp(
        replace(
            qp,
            gradient=qp.gradient / scale,
            rhs=qp.rhs / scale,
            lower=qp.lower / scale,
            upper=qp.upper / scale,
        )
    )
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


# SLSQP's iterations on the QP where HiGHS fails (badly scaled, near-slack cables of the
# coupled statics): each costs about m^2 and the coupled statics may ask for one such QP per
# linearisation step, so the budget shrinks with the cable count m: 500 up to 11 cables, 250
# for 16, 62 for 32, never under 50 (docs/benchmarks.md, "Figures behind the core's limits").
QP_SLSQP_MAX_ITER = 500
QP_SLSQP_WORK = 64_000  # iterations x cables^2


def qp_slsqp_iterations(m: int) -> int:
    return max(50, min(QP_SLSQP_MAX_ITER, QP_SLSQP_WORK // max(m * m, 1)))


def _slsqp_qp(qp: _QP) -> FloatArray | None:
    """SLSQP from a feasible point of HiGHS's LP; None where the LP finds none."""
    bounds = np.stack([qp.lower, qp.upper], axis=1)
    feasible = _highs_lp(np.zeros_like(qp.gradient), qp, bounds)
    if feasible.status != 0:
        return None
    result = slsqp(
        lambda v: 0.5 * v @ (qp.hessian_diagonal * v) + qp.gradient @ v,
        lambda v: qp.hessian_diagonal * v + qp.gradient,
        np.asarray(feasible.x, dtype=np.float64),
        bounds=bounds,
        equality=(lambda v: qp.matrix @ v - qp.rhs, lambda v: qp.matrix),
        ftol=1e-15,
        maxiter=qp_slsqp_iterations(qp.matrix.shape[1]),
    )
    return np.clip(np.asarray(result.x, dtype=np.float64), qp.lower, qp.upper)


def slsqp(
    objective: Function,
    gradient: Function,
    start: FloatArray,
    *,
    bounds: FloatArray | Sequence[tuple[float | None, float | None]],
    equality: tuple[Function, Function],
    inequality: tuple[Function, Function] | None = None,
    ftol: float,
    maxiter: int,
) -> OptimizeResult:
    """``scipy.optimize.minimize(method="SLSQP")`` of ``objective`` (with its ``gradient``) from
    ``start``, within ``bounds`` ((m, 2) or m pairs, None for no bound), subject to
    ``equality(x) = 0`` and ``inequality(x) >= 0``, each given as (function, Jacobian)."""
    constraints = [{"type": "eq", "fun": equality[0], "jac": equality[1]}]
    if inequality is not None:
        constraints.append({"type": "ineq", "fun": inequality[0], "jac": inequality[1]})

    def checked(x: FloatArray) -> Any:
        checkpoint()  # every evaluation: the caller may stop a long run (cdpr.cancel)
        return objective(x)

    return minimize(
        checked,
        start,
        jac=gradient,
        method="SLSQP",
        bounds=bounds,
        constraints=constraints,
        options={"ftol": ftol, "maxiter": maxiter},
    )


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
    solver.setOptionValue("time_limit", time_left())
    solver.setOptionValue("qp_iteration_limit", QP_ITERATION_LIMIT)
    solver.passModel(model)
    solver.run()
    checkpoint()  # a run stopped by the caller's deadline raises here
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.array(solver.getSolution().col_value, dtype=np.float64)
