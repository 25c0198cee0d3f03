"""Which points of a grid over a robot's box are wrench-feasible, as data or as a plot."""

from __future__ import annotations

from typing import Any

import numpy as np

from cdpr.robot import Robot
from cdpr.workspace import grid_points, is_feasible, resolve_box
from service.kit.errors import InvalidInput
from service.workspace.schemas import WorkspaceQuery

MAX_WORKSPACE_POINTS = 64_000


def grid_shape(query: WorkspaceQuery) -> tuple[int, int, int]:
    """The grid's shape; 422 naming `nz` beyond :data:`MAX_WORKSPACE_POINTS` points."""
    count = query.nx * query.ny * query.nz
    if count > MAX_WORKSPACE_POINTS:
        raise InvalidInput.at(("query", "nz"), f"nx × ny × nz = {count} points; at most "
                                               f"{MAX_WORKSPACE_POINTS}")
    return query.nx, query.ny, query.nz


def workspace_grid(robot: Robot, shape: tuple[int, int, int], *, cable_model: str,
                   tension_method: str, statics: str) -> dict[str, Any]:
    """Which points of a grid over the robot's box are wrench-feasible (seed Fig. 3)."""
    if robot.workspace_box is None:
        raise InvalidInput.at(("path", "robot_id"), "the robot has no `workspace_box` to grid")
    low, high = resolve_box(robot, None)
    points = grid_points((low, high), shape)
    with np.errstate(all="ignore"):
        feasible = is_feasible(robot, points, cable_model=cable_model,
                               tension_method=tension_method, statics=statics)
    return {"box": {"min": low.tolist(), "max": high.tolist()}, "shape": list(shape),
            "cable_model": cable_model, "tension_method": tension_method, "statics": statics,
            "points": points, "feasible": feasible.tolist(),
            "fraction": float(feasible.mean())}


def workspace_png(robot: Robot, shape: tuple[int, int, int], *, cable_model: str,
                  tension_method: str, statics: str) -> bytes:
    from cdpr import plots  # matplotlib: only for those who ask for a plot

    with np.errstate(all="ignore"):
        return plots.to_png(plots.workspace(robot, shape=shape, cable_model=cable_model,
                                            tension_method=tension_method, statics=statics))
