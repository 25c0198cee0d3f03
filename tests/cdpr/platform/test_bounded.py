"""The vectorised redundancy-one and -two solver (cdpr.bounded.vertices) against HiGHS per pose."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr.bounded import BoundedProblem, solve_bounded
from cdpr.bounded.per_pose import solve_per_pose
from cdpr.bounded.vertices import null_space_rows, solve_small_redundancy


def _problems(n: int, k: int, m: int, seed: int, *, linear: bool) -> BoundedProblem:
    rng = np.random.default_rng(seed)
    matrix = rng.normal(size=(n, k, m))
    inside = rng.uniform(20.0, 80.0, size=(n, m))
    # Half the right-hand sides from a point within the bounds (feasible), half at random.
    rhs = np.where(
        (np.arange(n) % 2 == 0)[:, None],
        np.einsum("nkm,nm->nk", matrix, inside),
        rng.normal(scale=200.0, size=(n, k)),
    )
    return BoundedProblem(
        matrix=matrix,
        rhs=rhs,
        lower=np.full((n, m), 10.0),
        upper=np.full((n, m), 100.0),
        linear_cost=rng.uniform(0.5, 1.5, size=(n, m)) if linear else None,
        quad_offset=rng.normal(scale=5.0, size=(n, m)),
        quad_scale=rng.uniform(0.5, 2.0, size=(n, m)),
    )


def test_null_space_rows() -> None:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 8, 50))
    r = rng.normal(size=(6, 50))
    particular, null, full_rank = null_space_rows(A, r)
    assert np.all(full_rank)
    for p in range(50):
        assert_allclose(A[..., p] @ particular[:, p], r[:, p], rtol=0, atol=1e-12)
        assert_allclose(particular[:, p], np.linalg.pinv(A[..., p]) @ r[:, p], atol=1e-12)
        assert_allclose(A[..., p] @ null[..., p], 0.0, atol=1e-13)
        assert_allclose(null[..., p].T @ null[..., p], np.eye(2), atol=1e-13)
    A[3, :, 7] = 2.0 * A[2, :, 7]  # two dependent rows: rank 5
    assert not null_space_rows(A, r)[2][7]


@pytest.mark.parametrize("linear", [True, False], ids=["lp", "quadratic"])
@pytest.mark.parametrize(("k", "m"), [(6, 8), (6, 7), (3, 5), (2, 4)])
def test_equals_highs_per_pose(k: int, m: int, linear: bool) -> None:
    problem = _problems(60, k, m, seed=k * 10 + m, linear=linear)
    x, status = solve_small_redundancy(problem)
    x_ref, status_ref = solve_per_pose(problem)
    assert status.tolist() == status_ref.tolist()
    assert "ok" in status.tolist() and "infeasible" in status.tolist()
    ok = status == "ok"
    assert_allclose(x[ok], x_ref[ok], rtol=0, atol=1e-6)
    residual = np.einsum("nkm,nm->nk", problem.matrix[ok], x[ok]) - problem.rhs[ok]
    assert np.max(np.abs(residual)) < 1e-8


def test_lp_ties_take_the_least_norm() -> None:
    # Equal costs along the null space: every feasible point is optimal; the least norm wins.
    n, k, m = 4, 6, 8
    rng = np.random.default_rng(3)
    matrix = rng.normal(size=(n, k, m))
    matrix[:, 0] = 1.0  # the first row is the sum: the sum of x is fixed, a tie everywhere
    inside = rng.uniform(30.0, 60.0, size=(n, m))
    problem = BoundedProblem(
        matrix=matrix,
        rhs=np.einsum("nkm,nm->nk", matrix, inside),
        lower=np.full((n, m), 10.0),
        upper=np.full((n, m), 100.0),
        linear_cost=np.ones((n, m)),
        quad_offset=np.zeros((n, m)),
        quad_scale=np.ones((n, m)),
    )
    x, status = solve_bounded(problem, np.ones(n, dtype=bool))
    least_norm, _ = solve_bounded(
        BoundedProblem(**{**problem.__dict__, "linear_cost": None}), np.ones(n, dtype=bool)
    )
    assert status.tolist() == ["ok"] * n
    assert_allclose(x, least_norm, rtol=0, atol=1e-9)
