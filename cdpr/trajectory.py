"""Trajectories as data, and their evaluation exactly and with a sag surrogate (seed section IV).

A :class:`Path` is a sequence of nodes (n, 3), or (n, 6) poses of a platform robot (x, y, z,
roll, pitch, yaw), with, optionally, the time at each node. Paths
are built by :func:`ellipse` (the seed's closed curve, eq. 7), :func:`waypoints` (linear motion
between points, the seed's Table II by :func:`table_ii`; orientations by spherical linear
interpolation) or :func:`explicit`; :func:`timed` adds
a constant-speed or trapezoidal velocity profile along the arc length. :func:`evaluate` solves
every node (nodes outside the workspace are flagged, never dropped) and, with a surrogate,
compares its predicted sag with the exact one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from cdpr.options import IKOptions
from cdpr.platform.pose import wrap_angles
from cdpr.positioning import PositioningError, check_models, positioning_error
from cdpr.robot import Robot, finite_number
from cdpr.statics import IKResult, inverse_kinematics
from cdpr.surrogate import SagModel, predict_sag
from cdpr.types import FloatArray

# The seed's Table II (m), P11 = P1; docs/physics.md corrects the misprinted second "P2" to P3.
TABLE_II = (
    (0.0, 0.0, 0.4),
    (1.5, 1.0, 0.9),
    (2.5, -0.5, 1.4),
    (1.5, -2.0, 1.9),
    (0.5, -0.5, 0.9),
    (-1.0, 1.0, 1.4),
    (-2.0, 2.0, 2.4),
    (-0.5, 3.0, 1.4),
    (1.5, 2.5, 0.9),
    (3.0, 1.5, 1.9),
    (0.0, 0.0, 0.4),
)


# Paths are evaluated in one vectorised call; beyond this many nodes, cut a path into parts.
MAX_NODES = 10_000_000


@dataclass(frozen=True)
class Path:
    """Nodes of a trajectory.

    Attributes
    ----------
    nodes : (n, 3) array, m, or (n, 6), m and rad (a platform's poses)
    segment : (n,) int array
        Index of the segment (between two waypoints) each node belongs to; 0 for curves.
    time : (n,) array, s, or None
        Time at each node, when the path is timed.
    name : str
    """

    nodes: FloatArray
    segment: np.ndarray
    time: FloatArray | None = None
    name: str = "path"

    @property
    def arc_length(self) -> FloatArray:
        """(n,) distance along the path from its first node, m (of the position)."""
        steps = np.linalg.norm(np.diff(self.nodes[:, :3], axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])


def _as_nodes(name: str, value: ArrayLike) -> FloatArray:
    """(n, 3) points or (n, 6) poses (one (3,) or (6,) row becomes (1, .)), as floats."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"`{name}` must be an array of numbers of shape (n, 3) or (n, 6)"
        ) from None
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] not in (3, 6):
        raise ValueError(f"`{name}` must have shape (n, 3) or (n, 6), got {array.shape}")
    return array


def _slerp(corners: FloatArray, segment: np.ndarray, fraction: FloatArray) -> FloatArray:
    """(n, 3) roll, pitch, yaw along the geodesics between the corners' orientations: node j at
    ``fraction[j]`` of the way from corner ``segment[j]`` to the next (the corners' own angles
    where the fraction is 0)."""
    rotations = Rotation.from_euler("xyz", corners[:, 3:])
    start = rotations[segment]
    turn = (start.inv() * rotations[np.minimum(segment + 1, corners.shape[0] - 1)]).as_rotvec()
    between = start * Rotation.from_rotvec(fraction[:, None] * turn)
    angles = wrap_angles(between.as_euler("xyz"))
    at_corner = fraction == 0
    angles[at_corner] = corners[segment[at_corner], 3:]
    return angles


def _positive(name: str, value: Any) -> float:
    return finite_number(name, value, strictly_positive=True)


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}, got {value!r}")
    return int(value)


def ellipse(
    center: ArrayLike = (0.0, 0.0, 1.0), radii: ArrayLike = (2.8, 1.5), nodes: int = 360
) -> Path:
    """The seed's closed curve (eq. 7): x = cx + a sin t, y = cy + b cos t, z = cz, t in [0, 2 pi).

    ``nodes`` points at equal steps of t; the first node is not repeated at the end.
    """
    c = np.asarray(center, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"`center` must be 3 finite numbers, got {center!r}")
    if r.shape != (2,) or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"`radii` must be 2 finite numbers > 0, got {radii!r}")
    count = _count("nodes", nodes, 3)
    if count > MAX_NODES:
        raise ValueError(f"`nodes` must be <= {MAX_NODES}, got {count}")
    t = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    points = np.stack(
        [c[0] + r[0] * np.sin(t), c[1] + r[1] * np.cos(t), np.full(count, c[2])], axis=1
    )
    return Path(nodes=points, segment=np.zeros(count, dtype=int), name="ellipse")


def waypoints(
    points: ArrayLike, *, step: float | None = None, nodes_per_segment: int | None = None
) -> Path:
    """Linear motion through ``points`` (k >= 2, (k, 3), m, or (k, 6) poses, m and rad).

    Each segment is cut into equal pieces no longer than ``step`` (m, of the position), or into
    ``nodes_per_segment`` pieces; every waypoint is a node, once. Poses turn along the shortest
    rotation between their waypoints' orientations at the rate the position moves (spherical
    linear interpolation).
    """
    corners = _as_nodes("points", points)
    if corners.shape[0] < 2 or not np.all(np.isfinite(corners)):
        raise ValueError("`points` must be at least 2 finite points (k, 3) or poses (k, 6)")
    if (step is None) == (nodes_per_segment is None):
        raise ValueError("give exactly one of `step` and `nodes_per_segment`")
    lengths = np.linalg.norm(np.diff(corners[:, :3], axis=0), axis=1)
    if step is not None:
        size = _positive("step", step)
        with np.errstate(over="ignore"):  # a subnormal step: infinitely many pieces, refused
            wanted = np.ceil(lengths / size - 1e-12)
        if not np.all(np.isfinite(wanted)) or float(np.sum(wanted)) > MAX_NODES:
            raise ValueError(f"`step` {size!r} would cut the path into more than {MAX_NODES} nodes")
        pieces = np.maximum(1, wanted).astype(int)
    else:
        count = _count("nodes_per_segment", nodes_per_segment, 1)
        if count * lengths.size > MAX_NODES:
            raise ValueError(f"`nodes_per_segment` would give more than {MAX_NODES} nodes")
        pieces = np.full(lengths.size, count)
    chunks = []
    segments = []
    fractions = []
    for i, count in enumerate(pieces):
        fraction = np.arange(count)[:, None] / count
        chunks.append(corners[i] + fraction * (corners[i + 1] - corners[i]))
        segments.append(np.full(count, i))
        fractions.append(fraction[:, 0])
    chunks.append(corners[-1:])
    segments.append(np.array([lengths.size - 1]))
    fractions.append(np.array([1.0]))
    nodes, segment = np.concatenate(chunks), np.concatenate(segments)
    if corners.shape[1] == 6:  # the angles were interpolated linearly above: slerp them
        nodes[:-1, 3:] = _slerp(corners, segment[:-1], np.concatenate(fractions)[:-1])
    return Path(nodes=nodes, segment=segment, name="waypoints")


def table_ii(step: float = 0.05) -> Path:
    """The seed's point-to-point path P1 -> ... -> P11 = P1 (Table II), cut every ``step`` m."""
    path = waypoints(np.array(TABLE_II), step=step)
    return replace(path, name="table_ii")


def explicit(nodes: ArrayLike, time: ArrayLike | None = None) -> Path:
    """A path given node by node (n >= 1; (n, 3) points or (n, 6) poses), optionally with
    increasing times (s)."""
    points = _as_nodes("nodes", nodes)
    if points.shape[0] < 1:
        raise ValueError("`nodes` must hold at least one node")
    times = None
    if time is not None:
        times = np.asarray(time, dtype=np.float64)
        if times.shape != (points.shape[0],) or not np.all(np.isfinite(times)):
            raise ValueError("`time` must be one finite time per node")
        if np.any(np.diff(times) <= 0):
            raise ValueError("`time` must increase strictly")
    return Path(
        nodes=points, segment=np.zeros(points.shape[0], dtype=int), time=times, name="explicit"
    )


def timed(path: Path, *, speed: float, acceleration: float | None = None) -> Path:
    """The path with a time at each node: constant ``speed`` (m/s) along the arc length or,
    with ``acceleration`` (m/s^2), a trapezoidal profile from rest to rest (triangular when the
    path is too short to reach ``speed``)."""
    v = _positive("speed", speed)
    a = None if acceleration is None else _positive("acceleration", acceleration)
    with np.errstate(over="ignore", invalid="ignore"):  # subnormal rates: refused below
        t = _timing(path.arc_length, v, a)
    if not np.all(np.isfinite(t)):
        rates = f"`speed` {v!r}" + ("" if a is None else f" and `acceleration` {a!r}")
        raise ValueError(f"{rates} too small: the times along the path overflow")
    return replace(path, time=t)


def _timing(s: FloatArray, v: float, a: float | None) -> FloatArray:
    total = float(s[-1])
    if a is None:
        return s / v
    ramp = v * v / a  # distance to accelerate and to brake, together
    if total <= ramp:  # triangular: peak speed sqrt(a total)
        half = 0.5 * total
        t_half = np.sqrt(2.0 * half / a)
        t = np.where(
            s <= half,
            np.sqrt(2.0 * s / a),
            2.0 * t_half - np.sqrt(np.maximum(2.0 * (total - s) / a, 0.0)),
        )
    else:
        t_ramp = v / a
        d_ramp = 0.5 * ramp
        cruise = (total - ramp) / v
        t = np.where(
            s <= d_ramp,
            np.sqrt(2.0 * s / a),
            np.where(
                s <= total - d_ramp,
                t_ramp + (s - d_ramp) / v,
                2.0 * t_ramp + cruise - np.sqrt(np.maximum(2.0 * (total - s) / a, 0.0)),
            ),
        )
    return np.asarray(t, dtype=np.float64)


@dataclass(frozen=True)
class TrajectoryEvaluation:
    """Per-node columns and a summary.

    Attributes
    ----------
    path : Path
    ik : IKResult
        The exact solution at every node (status per node: nodes outside the workspace are
        ``infeasible``, with NaN in their rows).
    in_workspace : (n,) bool array
    sag_predicted, error : (n, m) arrays, m, or None
        The surrogate's sag and surrogate minus exact (NaN outside the workspace).
    cable_length_predicted : (n, m) array, m, or None
        Exact chord plus predicted sag.
    cable_speed : (n, m) array, m/s, or None
        d L0 / dt, for a timed path.
    summary : dict
    positioning : PositioningError or None
        With ``position_error``: where the effector settles for each model's lengths (NaN
        outside the workspace); see :attr:`position_error` and :attr:`position_offset`.
    out_of_domain : (n,) bool array or None
        With a surrogate: the nodes outside the box it was trained on, where its sag is an
        extrapolation (their indices also in ``summary["nodes_out_of_domain"]``).
    """

    path: Path
    ik: IKResult
    in_workspace: np.ndarray
    sag_predicted: FloatArray | None
    error: FloatArray | None
    cable_length_predicted: FloatArray | None
    cable_speed: FloatArray | None
    summary: dict[str, Any] = field(default_factory=dict)
    positioning: PositioningError | None = None
    out_of_domain: np.ndarray | None = None

    @property
    def position_error(self) -> dict[str, FloatArray]:
        """Per model, the (n,) distance (m) from each node to where the effector settles."""
        return {} if self.positioning is None else self.positioning.error

    @property
    def position_offset(self) -> dict[str, FloatArray]:
        """Per model, the (n, 3) offset (m) from each node to where the effector settles."""
        return {} if self.positioning is None else self.positioning.offset


def evaluate(
    robot: Robot,
    path: Path,
    *,
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
    surrogate: SagModel | None = None,
    jump_threshold: float | None = None,
    position_error: Sequence[str] = (),
) -> TrajectoryEvaluation:
    """Solve every node exactly and, with ``surrogate``, compare its sag.

    Parameters
    ----------
    cable_model, tension_method, statics
        As in :func:`cdpr.statics.inverse_kinematics` (defaults ``catenary``, ``lp``,
        ``decoupled``).
    jump_threshold : float, N, optional
        A node where a cable's tension changes from the previous node by more than this is a
        tension jump. By default a change is a jump when it is larger than ten times that
        cable's median change between nodes along this path, and than 1 % of the robot's
        tension range: steps that stand out from the path's own smooth variation.
    position_error : sequence of {"straight", "decoupled", "surrogate", "coupled"}
        Models whose positioning error to compute at every node inside the workspace: where
        the effector settles (exact sagging cables) when the winches pay out that model's
        lengths (:mod:`cdpr.positioning`, with this ``tension_method``; ``surrogate`` needs
        ``surrogate``). The summary gains ``position_error``: max and RMSE (m) per model.
    """
    models = check_models(position_error, surrogate)
    ik = inverse_kinematics(
        robot,
        path.nodes,
        cable_model=cable_model,
        tension_method=tension_method,
        statics=statics,
    )
    inside = ik.ok
    low, high = (float(x) for x in robot.tension_limits)
    threshold = None if jump_threshold is None else _positive("jump_threshold", jump_threshold)
    predicted = error = predicted_length = out_of_domain = None
    if surrogate is not None:
        prediction = predict_sag(surrogate, ik, robot=robot)
        predicted, predicted_length = prediction.sag, prediction.cable_length
        out_of_domain = prediction.out_of_domain
        error = predicted - ik.sag_length
    speed = None
    if path.time is not None and path.nodes.shape[0] >= 2:
        speed = np.gradient(ik.cable_length, path.time, axis=0)
    summary = _summary(ik, inside, error, threshold, 0.01 * (high - low))
    if out_of_domain is not None:
        summary["nodes_out_of_domain"] = np.flatnonzero(out_of_domain).tolist()
    positioning = None
    if models:
        method = IKOptions.of(tension_method=tension_method).tension_method
        positioning = positioning_error(
            robot, path.nodes, models, tension_method=method, surrogate=surrogate, where=inside
        )
        summary["position_error"] = positioning.summary()
    return TrajectoryEvaluation(
        path=path,
        ik=ik,
        in_workspace=inside,
        sag_predicted=predicted,
        error=error,
        cable_length_predicted=predicted_length,
        cable_speed=speed,
        summary=summary,
        positioning=positioning,
        out_of_domain=out_of_domain,
    )


def _summary(
    ik: IKResult,
    inside: np.ndarray,
    error: FloatArray | None,
    threshold: float | None,
    floor: float,
) -> dict[str, Any]:
    tension = ik.tension_effector
    change = np.nan_to_num(np.abs(np.diff(tension, axis=0)), nan=0.0)  # (n - 1, m)
    if threshold is None:
        typical = np.median(change, axis=0) if change.shape[0] else np.zeros(change.shape[1])
        limit = np.maximum(10.0 * typical, floor)  # per cable
    else:
        limit = np.full(change.shape[1], threshold)
    jumps = np.flatnonzero(np.any(change > limit, axis=1)) + 1
    summary: dict[str, Any] = {
        "nodes": int(inside.size),
        "nodes_outside_workspace": np.flatnonzero(~inside).tolist(),
        "tension_jump_threshold": limit.tolist(),
        "tension_jumps": jumps.tolist(),
        "max_sag": float(np.nanmax(ik.sag_length)) if np.any(inside) else None,
        "min_sag": float(np.nanmin(ik.sag_length)) if np.any(inside) else None,
    }
    if error is not None:
        valid = np.isfinite(error)
        if np.any(valid):
            magnitude = np.where(valid, np.abs(error), -1.0)
            node, cable = np.unravel_index(int(np.argmax(magnitude)), magnitude.shape)
            summary.update(
                max_abs_error=float(magnitude[node, cable]),
                max_error_node=int(node),
                max_error_cable=int(cable),
                rmse=float(np.sqrt(np.mean(error[valid] ** 2))),
                rmse_per_cable=[
                    float(np.sqrt(np.nanmean(error[:, i] ** 2))) if np.any(valid[:, i]) else None
                    for i in range(error.shape[1])
                ],
            )
        else:
            summary.update(
                max_abs_error=None,
                max_error_node=None,
                max_error_cable=None,
                rmse=None,
                rmse_per_cable=[None] * error.shape[1],
            )
    return summary
