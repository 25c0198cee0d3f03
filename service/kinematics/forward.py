"""Forward kinematics over HTTP: validate, one vectorised ``cdpr.forward.forward_kinematics``
call per batch, and the column-oriented answer.

Small requests that reach the event loop together are solved in one core call, as ``ik``'s
are (batching.py): the batch is flushed by ``loop.call_soon``, so nothing waits on a timer.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import numpy as np

from cdpr.forward import FK_COLUMNS, FKResult, forward_kinematics
from cdpr.reasons import fk_reasons
from cdpr.robot import Robot
from service.kinematics.batching import MicroBatcher
from service.kinematics.forward_schemas import FKRequest
from service.kit.errors import InvalidInput, invalid_from_value_error, problem_entry

ALL_COLUMNS = ("status", *FK_COLUMNS)  # `status` always


def check_shape(request: FKRequest, robot: Robot) -> None:
    """422 naming every set of the wrong size (`cable_lengths[i]`) and `initial_poses` of
    another length than `cable_lengths`."""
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
    """The lengths (n, m) and the starts (n, 3) or None, as float arrays."""
    lengths = np.asarray(request.cable_lengths, dtype=np.float64)
    starts = (
        None
        if request.initial_poses is None
        else np.asarray(request.initial_poses, dtype=np.float64)
    )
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
    names = [name for name in ALL_COLUMNS if wanted is None or name in wanted or name == "status"]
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


def _solve_sets(
    context: tuple[Robot, str], items: list[tuple[np.ndarray, np.ndarray | None]]
) -> FKResult:
    robot, cable_model = context
    starts: np.ndarray | None = None
    if any(s is not None for _, s in items):
        starts = np.concatenate(
            [np.full((len(x), 3), np.nan) if s is None else s for x, s in items]
        )
    return compute(robot, np.concatenate([x for x, _ in items]), starts, cable_model)


class FKBatcher(MicroBatcher[tuple[np.ndarray, "np.ndarray | None"], FKResult]):
    """Small FK requests of the same robot revision and cable model, one core call per group
    (:class:`service.kinematics.batching.MicroBatcher`). A request without ``initial_poses``
    gets NaN starts, which the core reads as "the straight-cable start", so its rows are solved
    exactly as they would be alone."""

    def __init__(self, max_poses: int = 4096) -> None:
        super().__init__(_solve_sets, max_poses)

    async def solve(self, robot: Robot, revision: Hashable, request: FKRequest) -> FKResult:
        lengths, starts = arrays(request)
        return await self.submit(
            (revision, request.cable_model),
            (robot, request.cable_model),
            (lengths, starts),
            len(lengths),
        )
