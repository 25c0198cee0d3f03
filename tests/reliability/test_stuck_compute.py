"""A solve that hangs must not jam the compute pool (issue 23, item 1).

The hang is real: on some poses of many cables HiGHS 1.16's active-set QP cycles and, with its
default iteration limit (2^31 - 1), never returns. `data/highs_cycling_qp.json` holds one such
QP (found on a random 21-cable robot, also there) and two grid points of that robot's workspace
where the coupled statics meet it. The core now bounds every HiGHS call (an iteration limit,
and `time_limit` from the caller's deadline); the pool answers at the deadline even when a
thread does not come back (a fake stuck solver here: no real one is left after the fix), counts
that thread apart, and `/readyz` reports it."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import anyio
import numpy as np
import pytest
from sqlalchemy import select

from cdpr import cancel
from cdpr.bounded import per_pose
from service.db.deps import DATABASE
from service.db.tables import Team as TeamRow
from service.kit.compute import COMPUTE, STUCK_GRACE_SECONDS, ComputePool
from service.kit.errors import DeadlineExceeded, Unavailable
from service.robots import repository as robots_repository
from tests.service.conftest import Team, assert_problem

CASE = json.loads((Path(__file__).parent / "data" / "highs_cycling_qp.json").read_text())


def _cycling_qp() -> per_pose._QP:
    return per_pose._QP(**{name: np.array(value) for name, value in CASE["qp"].items()})


class _Deadline:
    """A ``should_stop`` with a deadline, as the compute pool hands the core."""

    def __init__(self, seconds: float) -> None:
        self.deadline = time.monotonic() + seconds

    def __call__(self) -> str | None:
        return "deadline" if time.monotonic() > self.deadline else None


def _highs_status(iteration_limit: int) -> Any:
    """HiGHS's model status on the (scaled) cycling QP with ``iteration_limit``."""
    import highspy

    qp = _cycling_qp()
    scale = qp.scale
    scaled = per_pose.replace(
        qp,
        gradient=qp.gradient / scale,
        rhs=qp.rhs / scale,
        lower=qp.lower / scale,
        upper=qp.upper / scale,
    )
    statuses: list[Any] = []
    original_run = highspy.Highs.run

    def run(solver: Any) -> Any:
        solver.setOptionValue("qp_iteration_limit", iteration_limit)
        result = original_run(solver)
        statuses.append(solver.getModelStatus())
        return result

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(highspy.Highs, "run", run)
        per_pose._highs_qp(scaled)
    return statuses[0]


def test_the_cycling_qp_is_real_and_now_bounded() -> None:
    import highspy

    # 50 times the bound, HiGHS still has not finished: it cycles (solved QPs take < 40).
    cycling = _highs_status(50 * per_pose.QP_ITERATION_LIMIT)
    assert cycling == highspy.HighsModelStatus.kIterationLimit
    start = time.monotonic()
    solution = per_pose._solve_qp(_cycling_qp())  # HiGHS gives up, SLSQP solves it
    seconds = time.monotonic() - start
    qp = _cycling_qp()
    assert solution is not None
    assert np.all(solution >= qp.lower - 1e-9) and np.all(solution <= qp.upper + 1e-9)
    assert np.max(np.abs(qp.matrix @ solution - qp.rhs)) <= 1e-6 * qp.scale
    print(f"cycling QP solved in {seconds:.3f} s")
    assert seconds < 2.0


def test_highs_stops_at_the_callers_deadline_without_its_iteration_limit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(per_pose, "QP_ITERATION_LIMIT", 2**31 - 1)
    start = time.monotonic()
    with pytest.raises(cancel.Cancelled, match="deadline"):
        with cancel.cancellable(_Deadline(0.4)):
            per_pose._solve_qp(_cycling_qp())
    assert time.monotonic() - start < 0.4 + 0.5


def test_time_left_is_the_deadline_bounded_by_the_per_call_cap() -> None:
    assert cancel.time_left() == cancel.SOLVER_CALL_SECONDS  # no caller
    with cancel.cancellable(_Deadline(2.0)):
        assert 1.5 < cancel.time_left() <= 2.0
    with cancel.cancellable(_Deadline(-1.0)), pytest.raises(cancel.Cancelled):
        cancel.time_left()


def test_a_stuck_thread_frees_the_pool_at_the_deadline() -> None:
    """A fake solver that ignores every checkpoint: its request is 504 at the deadline plus
    the grace, the budget is free, the thread is counted as stuck; the other thread still
    serves; with every thread stuck, new work is 503 at once; once it returns, all is well."""
    pool = ComputePool(threads=2, budget_seconds=10, deadline_seconds=0.3, inline_seconds=0)
    release = threading.Event()

    def stuck(_stop: Callable[[], str | None]) -> str:
        release.wait(30)
        return "late"

    async def scenario() -> None:
        start = time.monotonic()
        with pytest.raises(DeadlineExceeded):
            await pool.run(stuck, cost=5.0)
        took = time.monotonic() - start
        assert took < 0.3 + STUCK_GRACE_SECONDS + 0.5, took
        assert (pool.admitted, pool.admitted_seconds, pool.stuck) == (0, 0.0, 1)
        assert (pool.jammed() or "").startswith("jammed: 1 of 2")
        assert await pool.run(lambda stop: "served", cost=9.0) == "served"  # the budget is free
        with pytest.raises(DeadlineExceeded):
            await pool.run(stuck, cost=1.0)
        assert pool.stuck == 2
        start = time.monotonic()
        with pytest.raises(Unavailable, match="jammed"):
            await pool.run(lambda stop: "refused", cost=0.1)
        assert time.monotonic() - start < 0.1
        release.set()
        for _ in range(100):
            if pool.stuck == 0:
                break
            await anyio.sleep(0.02)
        assert pool.stuck == 0 and pool.jammed() is None
        assert await pool.run(lambda stop: "again", cost=1.0) == "again"

    try:
        anyio.run(scenario)
    finally:
        release.set()


def test_readyz_reports_a_jammed_pool(make_client: Callable[..., Any]) -> None:
    client = make_client(
        compute_threads=1,
        compute_budget_seconds=10,
        request_deadline_seconds=0.2,
        inline_compute_seconds=0,
    )
    pool = COMPUTE.of(client.app)
    release = threading.Event()
    try:
        with pytest.raises(DeadlineExceeded):
            anyio.run(lambda: pool.run(lambda stop: release.wait(30), cost=1.0))
        problem = assert_problem(client.get("/readyz"), 503)
        assert problem["checks"]["compute"].startswith("jammed: 1 of 1"), problem
        assert problem["checks"]["database"] == "ok"
    finally:
        release.set()
    for _ in range(100):
        if pool.stuck == 0:
            break
        time.sleep(0.02)
    ready = client.get("/readyz")
    assert ready.status_code == 200 and ready.json()["checks"]["compute"] == "ok", ready.text


def _stored_without_checks(client: Any, team: Team, config: dict[str, Any]) -> str:
    """A robot revision written straight to the database (as one registered before the
    physics checks); its id."""
    db = DATABASE.of(client.app)
    with db.write() as session:
        team_id = session.scalars(select(TeamRow.id).where(TeamRow.name == team.name)).one()
        row = robots_repository.add(
            session, team_id=team_id, name=config["name"], revision=1, config=config
        )
        robots_repository.invalidate(session)
        return str(row.id)


def test_the_issues_workspace_answers_by_its_deadline_and_leaves_the_pool_free(
    make_client: Callable[..., Any], team: Team
) -> None:
    """The request of the issue, on a robot where HiGHS cycles: 504 by the deadline + 1 s,
    no thread left stuck, the next IK request served."""
    deadline = 1.5
    client = make_client(request_deadline_seconds=deadline)
    headers = team.headers("write")
    # The fuzzer's robot (47.8 t on 21 cables of 3 kN) is refused at registration now (the
    # physics checks: 422 naming end_effector_mass); a revision stored before those checks
    # existed still reaches the solvers, so it is written here as such a revision.
    created = client.post("/api/v1/robots", json=CASE["robot"], headers=headers)
    assert_problem(created, 422, field="end_effector_mass")
    robot = _stored_without_checks(client, team, CASE["robot"])
    start = time.monotonic()
    answer = client.get(
        f"/api/v1/robots/{robot}/workspace",
        params={"cable_model": "catenary", "ny": 33, "nz": 8, "statics": "coupled"},
        headers=headers,
    )
    seconds = time.monotonic() - start
    print(f"21-cable coupled workspace: {answer.status_code} after {seconds:.2f} s")
    assert_problem(answer, 504)
    assert seconds < deadline + 1.0
    pool = COMPUTE.of(client.app)
    for _ in range(50):
        if pool.stuck == 0:
            break
        time.sleep(0.02)
    assert pool.stuck == 0 and pool.admitted == 0
    ik = client.post(
        f"/api/v1/robots/{robot}/ik",
        json={"poses": CASE["poses"][:1], "cable_model": "straight"},
        headers=headers,
    )
    assert ik.status_code == 200, ik.text
    assert client.get("/readyz").status_code == 200


def test_a_stop_answers_a_stuck_computation_within_the_grace() -> None:
    """Shutdown (cancel_all) or a client that left: a computation that ignores the stop is
    answered (503) and its budget freed STUCK_GRACE_SECONDS later, not at its deadline."""
    pool = ComputePool(threads=2, budget_seconds=10, deadline_seconds=30, inline_seconds=0)
    release = threading.Event()

    async def scenario() -> float:
        async def stop_soon() -> None:
            await anyio.sleep(0.2)
            assert pool.cancel_running("the server is shutting down") == 1

        start = time.monotonic()
        async with anyio.create_task_group() as group:
            group.start_soon(stop_soon)
            with pytest.raises(Unavailable, match="shutting down"):
                await pool.run(lambda stop: release.wait(30), cost=5.0)
        return time.monotonic() - start

    try:
        took = anyio.run(scenario)
    finally:
        release.set()
    assert took < 0.2 + STUCK_GRACE_SECONDS + 0.3, took
    assert pool.admitted == 0


def test_registration_is_bounded_when_its_checks_or_report_never_return(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A robot's checks and physics report are solves in the request: one that never returns
    is left behind after its bound, the robot stored unchecked (a warning says so) and without
    a report (the exact coupled statics its default)."""
    from cdpr import presets
    from service.robots import report, service

    release = threading.Event()

    def never(*_args: Any, **_kwargs: Any) -> Any:
        release.wait(30)
        raise AssertionError("released")

    monkeypatch.setattr(service, "check_robot", never)
    try:
        start = time.monotonic()
        warnings = service.check_physics(presets.paper(), seconds=0.2)
        assert time.monotonic() - start < 1.5
        assert [w["code"] for w in warnings] == ["checks_unfinished"]
        monkeypatch.setattr(report, "MAX_ABANDONED", 1)
        # One thread is left behind now: the next bounded call starts none and says so at once.
        start = time.monotonic()
        assert report.bounded(lambda: 1, seconds=5) == (False, None)
        assert time.monotonic() - start < 0.1
    finally:
        release.set()
    for _ in range(100):  # the thread ends once released, and the count goes back
        if report.bounded(lambda: 1, seconds=1) == (True, 1):
            break
        time.sleep(0.02)
    else:
        raise AssertionError("the abandoned thread was never counted off")
    with pytest.raises(ZeroDivisionError):
        report.bounded(lambda: 1 / 0, seconds=1)
