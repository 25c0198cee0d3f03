"""Which points of a grid over a robot's box are wrench-feasible, as data or as a plot."""

from __future__ import annotations

from typing import Any

import numpy as np

from cdpr.robot import Robot
from cdpr.surrogate import SagModel
from cdpr.workspace import grid_points, is_feasible, resolve_box
from service.kit.errors import InvalidInput
from service.workspace.schemas import WorkspaceQuery

MAX_WORKSPACE_POINTS = 64_000


def grid_shape(query: WorkspaceQuery) -> tuple[int, int, int]:
    """The grid's shape; 422 naming `nz` beyond :data:`MAX_WORKSPACE_POINTS` points."""
    count = query.nx * query.ny * query.nz
    if count > MAX_WORKSPACE_POINTS:
        raise InvalidInput.at(
            ("query", "nz"), f"nx × ny × nz = {count} points; at most {MAX_WORKSPACE_POINTS}"
        )
    return query.nx, query.ny, query.nz


def workspace_grid(
    robot: Robot,
    shape: tuple[int, int, int],
    *,
    cable_model: str,
    tension_method: str,
    statics: str,
) -> dict[str, Any]:
    """Which points of a grid over the robot's box are wrench-feasible (seed Fig. 3)."""
    if robot.workspace_box is None:
        raise InvalidInput.at(("path", "robot_id"), "the robot has no `workspace_box` to grid")
    low, high = resolve_box(robot, None)
    points = grid_points((low, high), shape)
    with np.errstate(all="ignore"):
        feasible = is_feasible(
            robot, points, cable_model=cable_model, tension_method=tension_method, statics=statics
        )
    return {
        "box": {"min": low.tolist(), "max": high.tolist()},
        "shape": list(shape),
        "cable_model": cable_model,
        "tension_method": tension_method,
        "statics": statics,
        "points": points,
        "feasible": feasible.tolist(),
        "fraction": float(feasible.mean()),
    }


def workspace_png(
    robot: Robot,
    shape: tuple[int, int, int],
    *,
    cable_model: str,
    tension_method: str,
    statics: str,
) -> bytes:
    from cdpr import plots  # matplotlib: only for those who ask for a plot

    if robot.workspace_box is None:  # the same 422 as the JSON form
        raise InvalidInput.at(("path", "robot_id"), "the robot has no `workspace_box` to grid")
    with np.errstate(all="ignore"):
        return plots.to_png(
            plots.workspace(
                robot,
                shape=shape,
                cable_model=cable_model,
                tension_method=tension_method,
                statics=statics,
            )
        )


def _position_map(
    robot: Robot,
    shape: tuple[int, int, int],
    model: str,
    *,
    tension_method: str,
    statics: str,
    surrogate: SagModel | None,
) -> Any:
    from cdpr.positioning import workspace_map

    if robot.workspace_box is None:
        raise InvalidInput.at(("path", "robot_id"), "the robot has no `workspace_box` to grid")
    with np.errstate(all="ignore"):
        return workspace_map(
            robot,
            (model,),
            shape=shape,
            tension_method=tension_method,
            statics=statics,
            surrogate=surrogate,
        )


def position_error_grid(
    robot: Robot,
    shape: tuple[int, int, int],
    model: str,
    *,
    tension_method: str,
    statics: str,
    surrogate: SagModel | None = None,
) -> dict[str, Any]:
    """The positioning error (m) of ``model`` at every feasible point of the grid
    (``cdpr.positioning.workspace_map``); NaN (null) elsewhere."""
    found = _position_map(
        robot, shape, model, tension_method=tension_method, statics=statics, surrogate=surrogate
    )
    low, high = found.box
    return {
        "box": {"min": low.tolist(), "max": high.tolist()},
        "shape": list(shape),
        "quantity": "position_error",
        "model": model,
        "cable_model": "catenary",
        "tension_method": tension_method,
        "statics": statics,
        "points": found.points,
        "feasible": found.feasible.tolist(),
        "fraction": float(found.feasible.mean()),
        "position_error": np.ascontiguousarray(found.result.error[model]),
        "status": found.result.status[model].tolist(),
        "summary": found.summary()[model],
    }


def position_error_png(
    robot: Robot,
    shape: tuple[int, int, int],
    model: str,
    *,
    tension_method: str,
    statics: str,
    surrogate: SagModel | None = None,
    z: float | None = None,
) -> bytes:
    from cdpr import plots

    found = _position_map(
        robot, shape, model, tension_method=tension_method, statics=statics, surrogate=surrogate
    )
    return plots.to_png(plots.position_error_map(found, model, z=z))
