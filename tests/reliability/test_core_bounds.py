"""The core's long computations are bounded (issue 15, item 2): the SLSQP fallbacks of the
coupled statics have an iteration budget that shrinks with the cable count (a 32-cable pose
took 35 s before, with 500 iterations per QP; the issue measured 182 s for another), and every
long loop stops when its caller asks (cdpr.cancel)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from scipy.optimize import minimize

from cdpr.bounded import per_pose
from cdpr.cancel import Cancelled, cancellable, checkpoint
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from tests.reliability.served import many_cables, slow_poses


def robot_of(m: int, seed: int = 1) -> Robot:
    return Robot.from_dict(many_cables(m, seed))


def counting_minimize(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Patch the core's SLSQP call to record each run's iteration count."""
    iterations: list[int] = []

    def counted(*args: Any, **kwargs: Any) -> Any:
        result = minimize(*args, **kwargs)
        iterations.append(int(result.nit))
        return result

    monkeypatch.setattr(per_pose, "minimize", counted)
    return iterations


def test_the_qp_fallback_budget_shrinks_with_the_cable_count() -> None:
    assert per_pose.qp_slsqp_iterations(4) == per_pose.QP_SLSQP_MAX_ITER
    assert per_pose.qp_slsqp_iterations(32) < per_pose.qp_slsqp_iterations(16)
    assert per_pose.qp_slsqp_iterations(10_000) == 50


def test_a_32_cable_pose_ends_with_a_status_in_bounded_iterations(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    robot = robot_of(32)
    iterations = counting_minimize(monkeypatch)
    # The second of these poses took 35 s before the budget (500 iterations per QP).
    poses = np.array(slow_poses(3))
    start = time.perf_counter()
    result = inverse_kinematics(robot, poses, statics="coupled")
    seconds = time.perf_counter() - start
    assert set(result.status) <= {"ok", "infeasible", "not_converged", "invalid"}
    ok = result.ok
    # What is ok is balanced: the bound did not let an unfinished point through.
    assert np.all(np.nan_to_num(result.residual_force[ok], nan=np.inf) < 1e-6)
    qp_budget = per_pose.qp_slsqp_iterations(32)
    assert max(iterations) <= max(qp_budget, 100)  # the coupled fallback: 100 per round
    print(
        f"32 cables, coupled, 3 poses: {seconds:.2f} s, {len(iterations)} SLSQP runs, "
        f"{sum(iterations)} iterations, statuses {list(result.status)}"
    )
    assert seconds < 30  # a generous bound (one pose was 35 s before); the bench measures it


def test_a_coupled_solve_stops_soon_after_it_is_asked_to() -> None:
    robot = robot_of(16, seed=0)
    poses = np.array(slow_poses(40, seed=0))
    stop_at = time.monotonic() + 0.3

    def should_stop() -> str | None:
        return "deadline" if time.monotonic() > stop_at else None

    start = time.monotonic()
    with pytest.raises(Cancelled) as stopped:
        inverse_kinematics(robot, poses, statics="coupled", should_stop=should_stop)
    assert stopped.value.reason == "deadline"
    assert time.monotonic() - start < 0.3 + 1.5


def test_large_batches_stop_between_blocks() -> None:
    robot = robot_of(4)
    poses = np.tile([[0.1, 0.2, 1.5]], (40_000, 1))
    calls = []

    def should_stop() -> str | None:
        calls.append(1)
        return "client disconnected" if len(calls) > 1 else None

    with pytest.raises(Cancelled, match="client disconnected"):
        inverse_kinematics(robot, poses, cable_model="straight", should_stop=should_stop)


def test_cancellable_is_scoped() -> None:
    with cancellable(lambda: "stop"):
        with pytest.raises(Cancelled):
            checkpoint()
    checkpoint()  # outside: nothing to stop
    result = inverse_kinematics(robot_of(4), [0.1, 0.2, 1.5], should_stop=lambda: None)
    assert result.status.shape == (1,)
