"""Build the path, evaluate it with ``cdpr.trajectory`` in one call, and serialise it."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from cdpr.costs import estimate_fk_seconds, estimate_ik_seconds
from cdpr.reasons import MOSTLY, ik_reasons, outside_frame, unit_hints
from cdpr.robot import Robot
from cdpr.surrogate import SagModel
from cdpr.trajectory import (
    TABLE_II,
    Path,
    TrajectoryEvaluation,
    ellipse,
    evaluate,
    explicit,
    table_ii,
)
from cdpr.trajectory import timed as with_timing
from cdpr.trajectory import waypoints as waypoint_path
from service.kit.errors import InvalidInput, PayloadTooLarge, invalid_from_value_error
from service.trajectories.schemas import (
    EllipsePath,
    NodesPath,
    TableIIPath,
    TrajectoryRequest,
    WaypointsPath,
)

# The plot names and the `cdpr.plots` function drawing each (matplotlib is imported by the
# first plot asked for, not by the service's start-up).
PLOTS = {
    "sag": "trajectory_sag",
    "lengths": "trajectory_lengths",
    "tensions": "trajectory_tensions",
    "position_error": "position_error_along_path",
}


def check_position_error(
    models: Sequence[str],
    has_surrogate: bool,
    loc: tuple[str | int, ...] = ("body", "position_error"),
) -> None:
    """422 naming ``position_error`` for a model named twice, or ``surrogate`` without one."""
    if len(set(models)) != len(models):
        raise InvalidInput.at(loc, f"`position_error` names a model twice: {list(models)}")
    if "surrogate" in models and not has_surrogate:
        raise InvalidInput.at(
            loc,
            "`position_error` includes 'surrogate': give the "
            "`surrogate` whose predicted lengths to follow",
        )


def _refuse_many_pieces(points: Any, step: float, max_nodes: int) -> None:
    """Count first: a tiny step must not build millions of nodes only to refuse them."""
    lengths = np.linalg.norm(np.diff(np.asarray(points, dtype=float)[:, :3], axis=0), axis=1)
    with np.errstate(over="ignore"):  # a subnormal step: infinitely many pieces
        count = float(np.sum(np.ceil(lengths / step)))
    if not np.isfinite(count) or count > max_nodes:
        raise PayloadTooLarge(
            f"`path.step` {step!r} cuts the path into more than "
            f"{max_nodes} nodes, the limit per request"
        )


def build_path(request: TrajectoryRequest, max_nodes: int, robot: Robot | None = None) -> Path:
    """The request's path; with ``robot``, its nodes checked against the poses the robot takes
    and a platform robot's positions made 6-number poses at zero orientation."""
    if robot is not None:
        check_pose_sizes(robot, request)
    spec = request.path
    if isinstance(spec, WaypointsPath) and spec.step is not None:
        _refuse_many_pieces(spec.points, spec.step, max_nodes)
    elif isinstance(spec, TableIIPath):
        _refuse_many_pieces(TABLE_II, spec.step, max_nodes)
    try:
        if isinstance(spec, EllipsePath):
            path = ellipse(center=spec.center, radii=spec.radii, nodes=spec.nodes)
        elif isinstance(spec, WaypointsPath):
            path = waypoint_path(
                np.array(spec.points), step=spec.step, nodes_per_segment=spec.nodes_per_segment
            )
        elif isinstance(spec, TableIIPath):
            path = table_ii(step=spec.step)
        else:
            assert isinstance(spec, NodesPath)
            path = explicit(np.array(spec.nodes), time=spec.time)
    except ValueError as error:
        raise invalid_from_value_error(error, prefix=("body", "path")) from None
    if path.nodes.shape[0] > max_nodes:
        raise PayloadTooLarge(
            f"`path` has {path.nodes.shape[0]} nodes; the limit per request is {max_nodes}"
        )
    if request.timing is not None:
        try:
            path = with_timing(
                path, speed=request.timing.speed, acceleration=request.timing.acceleration
            )
        except ValueError as error:
            raise invalid_from_value_error(error, prefix=("body", "timing")) from None
    return path if robot is None else with_orientation_columns(robot, path)


def check_pose_sizes(robot: Robot, request: TrajectoryRequest) -> None:
    """422 naming the path's `points` or `nodes` when their poses are not what the robot
    takes: 3 numbers for a point mass; 3 (zero orientation) or 6 for a platform robot, the
    same for every node."""
    spec = request.path
    if isinstance(spec, WaypointsPath):
        rows, field = spec.points, "points"
    elif isinstance(spec, NodesPath):
        rows, field = spec.nodes, "nodes"
    else:
        return
    sizes = {len(row) for row in rows}
    for index, row in enumerate(rows):
        if len(row) == 6 and robot.platform is None:
            raise InvalidInput.at(
                ("body", "path", field, index),
                "a point-mass robot's nodes are 3 numbers [x, y, z]; 6 (with an orientation) "
                "need a robot with a `platform`",
            )
        if len(sizes) > 1 and len(row) != len(rows[0]):
            raise InvalidInput.at(
                ("body", "path", field, index),
                f"every node has {len(rows[0])} numbers like the first; this one {len(row)}",
            )


def with_orientation_columns(robot: Robot, path: Path) -> Path:
    """A platform robot's path of positions as 6-number poses at zero orientation (so the
    answer's `nodes` carry the orientation); other paths unchanged."""
    if robot.platform is None or path.nodes.shape[1] == 6:
        return path
    nodes = np.hstack([path.nodes, np.zeros((path.nodes.shape[0], 3))])
    return dataclasses.replace(path, nodes=nodes)


def check_in_frame(robot: Robot, request: TrajectoryRequest) -> None:
    """422 naming the path's points when most of them lie outside the robot's frame (before a
    path in mm is cut into a hundred thousand nodes outside it); first the nodes' sizes
    (:func:`check_pose_sizes`)."""
    check_pose_sizes(robot, request)
    spec = request.path
    if isinstance(spec, WaypointsPath):
        points, field = np.asarray(spec.points, dtype=float)[:, :3], "points"
    elif isinstance(spec, NodesPath):
        points, field = np.asarray(spec.nodes, dtype=float)[:, :3], "nodes"
    elif isinstance(spec, EllipsePath):
        c, (a, b) = spec.center, spec.radii
        points = np.array(
            [
                [c[0] + a, c[1], c[2]],
                [c[0] - a, c[1], c[2]],
                [c[0], c[1] + b, c[2]],
                [c[0], c[1] - b, c[2]],
            ]
        )
        field = "center"
    else:
        return
    outside = outside_frame(robot, points)
    if np.sum(outside) < MOSTLY * len(points) or not np.any(outside):
        return
    reason = np.full(len(points), None, dtype=object)
    reason[outside] = "outside_frame"
    hint = unit_hints(robot, points, reason, noun="points of the path")
    raise InvalidInput.at(("body", "path", field), hint[0] if hint else "outside the frame")


def run(
    robot: Robot, request: TrajectoryRequest, max_nodes: int, surrogate: SagModel | None = None
) -> TrajectoryEvaluation:
    check_in_frame(robot, request)
    return evaluate_path(robot, request, build_path(request, max_nodes, robot), surrogate)


# Seconds to render a trajectory plot: fixed, and per node and cable (matplotlib draws a line
# per cable; 6.5 s measured for 12,712 nodes of 8 cables, issue 23), taken high.
PNG_SECONDS = 0.5
PNG_PER_NODE_CABLE = 1e-4


def estimate_seconds(
    robot: Robot,
    request: TrajectoryRequest,
    path: Path,
    surrogate: SagModel | None,
    *,
    plot: bool,
) -> float:
    """Estimated seconds of :func:`evaluate_path` (and its plot) for the compute pool: the IK of
    every node, the surrogate's (a straight IK), and per ``position_error`` model its lengths
    and the forward kinematics of the sagging cables."""
    n, m = int(path.nodes.shape[0]), robot.n_cables
    cost = estimate_ik_seconds(n, m, request.cable_model, request.statics)
    if surrogate is not None:
        cost += estimate_ik_seconds(n, m, "straight", request.statics)
    for model in request.position_error:
        kind = "straight" if model in ("straight", "surrogate") else "catenary"
        statics = "coupled" if model == "coupled" else "decoupled"
        cost += estimate_ik_seconds(n, m, kind, statics) + estimate_fk_seconds(n, m)
    if plot:
        cost += PNG_SECONDS + PNG_PER_NODE_CABLE * n * m
    return cost


def evaluate_path(
    robot: Robot, request: TrajectoryRequest, path: Path, surrogate: SagModel | None = None
) -> TrajectoryEvaluation:
    """``path`` solved with the request's methods (and compared with ``surrogate``)."""
    with np.errstate(all="ignore"):
        return evaluate(
            robot,
            path,
            cable_model=request.cable_model,
            tension_method=request.tension_method,
            statics=request.statics,
            surrogate=surrogate,
            jump_threshold=request.jump_threshold,
            position_error=tuple(request.position_error),
        )


def columns(
    result: TrajectoryEvaluation,
    robot_id: str,
    request: TrajectoryRequest,
    robot: Robot | None = None,
) -> dict[str, Any]:
    """Per-node columns (lists indexed by node) and the summary, ready for orjson; with
    ``robot``, the ``reason`` of every node not ``ok`` and the ``hints`` of the path
    (``cdpr.reasons``: a node whose cable dips below the floor is made ``infeasible``)."""
    ik = result.ik
    reasons: dict[str, Any] = {}
    if robot is not None:
        ik, reason = ik_reasons(robot, ik)
        reasons = {
            "reason": reason.tolist(),
            "hints": unit_hints(robot, ik.poses, reason, noun="nodes"),
        }
    out: dict[str, Any] = {
        "robot_id": robot_id,
        "path": result.path.name,
        "n_nodes": int(result.path.nodes.shape[0]),
        "cable_model": request.cable_model,
        "tension_method": request.tension_method,
        "statics": request.statics,
        "nodes": result.path.nodes,
        "segment": result.path.segment.tolist(),
        "time": result.path.time,
        "in_workspace": result.in_workspace.tolist(),
        **ik.to_columns(
            (
                "status",
                "chord_length",
                "cable_length",
                "sag_length",
                "max_deflection",
                "tension_effector",
                "tension_anchor",
            ),
            as_lists=False,
        ),
        **reasons,
        "cable_speed": result.cable_speed,
        # orjson serialises C-contiguous arrays only.
        "sag_predicted": _contiguous(result.sag_predicted),
        "cable_length_predicted": _contiguous(result.cable_length_predicted),
        "error": _contiguous(result.error),
        "out_of_domain": None if result.out_of_domain is None else result.out_of_domain.tolist(),
        "summary": result.summary,
    }
    if result.positioning is not None:
        out["position_error"] = position_columns(result)
    return out


def position_columns(result: TrajectoryEvaluation) -> dict[str, dict[str, Any]]:
    """Per model: ``position_error`` (n,), ``offset`` (n, 3), m, ``reached`` (n, 3), or a
    platform's (n, 6) poses, and ``status`` (n,); a platform's ``orientation_error`` (n,), rad
    — arrays for orjson, NaN (null) where the node has none."""
    positioning = result.positioning
    assert positioning is not None
    turned = positioning.orientation_error
    return {
        model: {
            "status": positioning.status[model].tolist(),
            "position_error": np.ascontiguousarray(positioning.error[model]),
            "offset": np.ascontiguousarray(positioning.offset[model]),
            "reached": np.ascontiguousarray(positioning.reached[model]),
            **(
                {"orientation_error": np.ascontiguousarray(turned[model])}
                if model in turned
                else {}
            ),
        }
        for model in positioning.models
    }


def _contiguous(values: np.ndarray | None) -> np.ndarray | None:
    return None if values is None else np.ascontiguousarray(values)


def png(result: TrajectoryEvaluation, plot: str, robot: Robot | None = None) -> bytes:
    """The plot as PNG; the tensions plot draws ``robot``'s tension limits."""
    import matplotlib

    from cdpr import plots

    # Agg draws a line in one call that holds the GIL (a 6,000-node line: up to 180 ms, which the
    # event loop waits for even with the plot in another thread); drawn in chunks of this many
    # points, the GIL is released between them (max hold 48 ms measured, same render time).
    matplotlib.rcParams["agg.path.chunksize"] = 1000
    if plot == "tensions":
        return plots.to_png(plots.trajectory_tensions(result, robot))
    if plot == "position_error" and result.positioning is None:
        raise InvalidInput.at(
            ("query", "plot"),
            "`plot=position_error` needs the models in the body's `position_error`",
        )
    return plots.to_png(getattr(plots, PLOTS[plot])(result))
