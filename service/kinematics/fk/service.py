"""Forward kinematics as a use-case: a validated ``fk`` body checked against the robot, one
vectorised ``cdpr.forward.forward_kinematics`` call (small requests that arrive together share
one, service.kinematics.batching), and the column-oriented answer."""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import fields as dataclass_fields
from typing import Any

import numpy as np
from starlette.requests import Request

from cdpr.cancel import call_cancellable
from cdpr.costs import estimate_fk_seconds
from cdpr.forward import FK_COLUMNS, FKResult, forward_kinematics
from cdpr.reasons import fk_reasons
from cdpr.robot import Robot
from service.kinematics.batching import Batcher
from service.kinematics.deps import FKBatcher, FKSets, KinematicsCall
from service.kinematics.fk.schemas import FKRequest
from service.kinematics.poses import check_poses, pose_rows, widen
from service.kit.compute import ComputePool
from service.kit.errors import InvalidInput, invalid_from_value_error, problem_entry
from service.kit.responses import dumps

ALL_COLUMNS = ("status", *FK_COLUMNS, "residual_moment")  # `status` always

# As for `ik`: requests of at most this many sets whose estimated cost (cdpr.costs) is under
# the pool's inline threshold are solved on the event loop, those that arrive together in one
# core call; the rest in the bounded compute pool (service.kit.compute). An FK set costs more
# than an IK pose (docs/benchmarks.md), hence the lower bound than ``ik``'s.
INLINE_SETS = 32


async def answer(
    body: FKRequest, call: KinematicsCall, pool: ComputePool, request: Request
) -> bytes:
    """The JSON answer of an ``fk`` body; the computation stops when ``request``'s client goes
    away."""
    robot, solved_id = call.loaded.robot, call.loaded.id
    call.check_size("cable_lengths", "sets", len(body.cable_lengths))
    check_shape(body, robot)
    cost = estimate_fk_seconds(len(body.cable_lengths), robot.n_cables)
    if len(body.cable_lengths) <= INLINE_SETS and pool.is_inline(cost):
        result = await call.services.fk_batcher.solve(robot, solved_id, body)
        return dumps(columns(result, solved_id, body, robot))
    return await pool.run(
        lambda stop: dumps(call_cancellable(stop, solve, robot, solved_id, body)),
        cost=cost,
        request=request,
    )


def check_shape(request: FKRequest, robot: Robot) -> None:
    """422 naming every set of the wrong size (`cable_lengths[i]`), `initial_poses` of
    another length than `cable_lengths` and 6-number starts of a point-mass robot
    (`initial_poses[i]`)."""
    if request.initial_poses is not None:
        check_poses(robot, request.initial_poses, "initial_poses")
    m = robot.n_cables
    errors = [
        problem_entry(
            ("body", "cable_lengths", i),
            f"holds {len(row)} lengths; robot {robot.name!r} has {m} cables",
        )
        for i, row in enumerate(request.cable_lengths)
        if len(row) != m
    ]
    if request.initial_poses is not None and len(request.initial_poses) != len(
        request.cable_lengths
    ):
        errors.append(
            problem_entry(
                ("body", "initial_poses"),
                f"holds {len(request.initial_poses)} poses; give one "
                f"per set of `cable_lengths` ({len(request.cable_lengths)})",
            )
        )
    if errors:
        shown = "; ".join(f"`{entry['field']}` {entry['message']}" for entry in errors[:3])
        more = f" (and {len(errors) - 3} more)" if len(errors) > 3 else ""
        raise InvalidInput(shown + more, errors=errors)


def arrays(request: FKRequest) -> tuple[np.ndarray, np.ndarray | None]:
    """The lengths (n, m) and the starts (n, 3) or (n, 6), or None, as float arrays."""
    lengths = np.asarray(request.cable_lengths, dtype=np.float64)
    starts = None if request.initial_poses is None else pose_rows(request.initial_poses)
    return lengths, starts


def compute(
    robot: Robot, lengths: np.ndarray, starts: np.ndarray | None, cable_model: str
) -> FKResult:
    """One vectorised core call."""
    try:
        with np.errstate(all="ignore"):
            return forward_kinematics(robot, lengths, cable_model=cable_model, initial_poses=starts)
    except ValueError as error:
        raise invalid_from_value_error(error) from None


def columns(
    result: FKResult, robot_id: str, request: FKRequest, robot: Robot | None = None
) -> dict[str, Any]:
    """The response body: numpy arrays for numbers (orjson writes NaN as null), lists for
    ``status`` and ``within_limits`` (null where the set is not ok); with ``robot``, the
    ``reason`` of every set and the ``hints`` of the batch (``cdpr.reasons.fk_reasons``)."""
    wanted = None if request.fields is None else set(request.fields)
    # A platform robot's result has `residual_moment` too (cdpr.platform.forward); a point
    # mass's has not (asked for in `fields`, it is left out), its answer the one it always was.
    result_fields = {f.name for f in dataclass_fields(result)}
    names = [
        name
        for name in ALL_COLUMNS
        if name == "status" or (name in result_fields and (wanted is None or name in wanted))
    ]
    out: dict[str, Any] = {
        "robot_id": robot_id,
        "n_poses": int(result.poses.shape[0]),
        "cable_model": request.cable_model,
    }
    out.update(
        result.to_columns([name for name in names if name != "within_limits"], as_lists=False)
    )
    if robot is not None:
        reason, hints = fk_reasons(robot, result)
        out["reason"] = reason.tolist()
        out["hints"] = hints
    if "within_limits" in names:
        out["within_limits"] = [
            bool(flag) if ok else None
            for flag, ok in zip(result.within_limits.tolist(), result.ok.tolist(), strict=True)
        ]
    return out


def solve(robot: Robot, robot_id: str, request: FKRequest) -> dict[str, Any]:
    lengths, starts = arrays(request)
    return columns(compute(robot, lengths, starts, request.cable_model), robot_id, request, robot)


def _split(body: FKRequest) -> tuple[Hashable, FKSets, int]:
    lengths, starts = arrays(body)
    return body.cable_model, (lengths, starts), len(lengths)


def _solve_group(robot: Robot, body: FKRequest, items: list[FKSets]) -> FKResult:
    """One core call for the sets of a group; a request without ``initial_poses`` gets NaN
    starts, which the core reads as "the straight-cable start", so its rows are solved exactly
    as they would be alone."""
    starts: np.ndarray | None = None
    if any(s is not None for _, s in items):
        size = robot.pose_size
        starts = np.concatenate(
            [np.full((len(x), size), np.nan) if s is None else widen(s, size) for x, s in items]
        )
    return compute(robot, np.concatenate([x for x, _ in items]), starts, body.cable_model)


def fk_batcher() -> FKBatcher:
    """The batcher of small FK requests: one core call per robot revision and cable model."""
    return Batcher(_split, _solve_group)
