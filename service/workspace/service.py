"""Which points of a grid over a robot's box are wrench-feasible, as data or as a plot."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cdpr.platform.orientations import resolve_orientation
from cdpr.robot import Robot
from cdpr.surrogate import SagModel
from cdpr.types import FloatArray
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


def orientation_of(robot: Robot, orientation: list[float] | None) -> FloatArray | None:
    """The (roll, pitch, yaw) held at every grid point, rad: None (zero) if not given; a 422
    naming `orientation` for a point-mass robot or other than 3 angles."""
    try:
        return resolve_orientation(robot, orientation)
    except ValueError as error:
        raise InvalidInput.at(("query", "orientation"), str(error)) from None


def _orientation_field(robot: Robot, angles: FloatArray | None) -> dict[str, Any]:
    """A platform robot's answer names its orientation (zero if none was given)."""
    if robot.platform is None:
        return {}
    return {"orientation": [0.0, 0.0, 0.0] if angles is None else angles.tolist()}


def workspace_grid(
    robot: Robot,
    shape: tuple[int, int, int],
    *,
    cable_model: str,
    tension_method: str,
    statics: str,
    orientation: FloatArray | None = None,
) -> dict[str, Any]:
    """Which points of a grid over the robot's box are wrench-feasible (seed Fig. 3); a
    platform robot held at ``orientation`` (rad, default zero) at every point."""
    if robot.workspace_box is None:
        raise InvalidInput.at(("path", "robot_id"), "the robot has no `workspace_box` to grid")
    low, high = resolve_box(robot, None)
    points = grid_points((low, high), shape)
    with np.errstate(all="ignore"):
        feasible = is_feasible(
            robot,
            points,
            cable_model=cable_model,
            tension_method=tension_method,
            statics=statics,
            orientation=orientation,
        )
    return {
        "box": {"min": low.tolist(), "max": high.tolist()},
        "shape": list(shape),
        **_orientation_field(robot, orientation),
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
    orientation: FloatArray | None = None,
) -> bytes:
    from cdpr import plots  # matplotlib: only for those who ask for a plot

    if robot.workspace_box is None:  # the same 422 as the JSON form
        raise InvalidInput.at(("path", "robot_id"), "the robot has no `workspace_box` to grid")
    if orientation is not None and np.any(orientation != 0):
        # cdpr.plots.workspace draws the zero orientation only.
        raise InvalidInput.at(
            ("query", "orientation"),
            "the PNG plot is drawn at zero orientation only; ask `format=json` for another",
        )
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
    surrogate: SagModel | None = None,
    orientation: FloatArray | None = None,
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
            orientation=orientation,
        )


def position_error_grid(
    robot: Robot,
    shape: tuple[int, int, int],
    model: str,
    *,
    tension_method: str,
    statics: str,
    surrogate: SagModel | None = None,
    orientation: FloatArray | None = None,
) -> dict[str, Any]:
    """The positioning error (m) of ``model`` at every feasible point of the grid
    (``cdpr.positioning.workspace_map``); NaN (null) elsewhere. A platform robot's map also
    has the orientation's error (rad) at each point, apart from the position's."""
    found = _position_map(
        robot,
        shape,
        model,
        tension_method=tension_method,
        statics=statics,
        surrogate=surrogate,
        orientation=orientation,
    )
    low, high = found.box
    turned = found.result.orientation_error.get(model)
    return {
        "box": {"min": low.tolist(), "max": high.tolist()},
        "shape": list(shape),
        **_orientation_field(robot, orientation),
        "quantity": "position_error",
        "model": model,
        "cable_model": "catenary",
        "tension_method": tension_method,
        "statics": statics,
        "points": np.ascontiguousarray(found.points[:, :3]),
        "feasible": found.feasible.tolist(),
        "fraction": float(found.feasible.mean()),
        "position_error": np.ascontiguousarray(found.result.error[model]),
        **({} if turned is None else {"orientation_error": np.ascontiguousarray(turned)}),
        "status": found.result.status[model].tolist(),
        "summary": found.summary()[model],
    }


def position_error_png(
    robot: Robot,
    shape: tuple[int, int, int],
    model: str,
    *,
    z: float | None = None,
    **options: Any,
) -> bytes:
    """The heatmap of :func:`position_error_grid`'s map (``options``: its keywords) at the
    grid layer nearest ``z``."""
    from cdpr import plots

    found = _position_map(robot, shape, model, **options)
    # The heatmap reads the grid's positions: a platform's poses without their angles.
    found = dataclasses.replace(found, points=found.points[:, :3])
    return plots.to_png(plots.position_error_map(found, model, z=z))
