"""Why a pose is not ``ok``, derived after the solve from its status and the geometry; the
elastic stretch and the sag of a solved cable, apart; hints about units for a whole batch.

Nothing here changes a solver: it reads an :class:`cdpr.statics.IKResult` or
:class:`cdpr.forward.FKResult` and the robot.

The floor (docs/physics.md, "Reasons and the floor") is the robot's ``floor`` where it has one;
else it is at z = min(0, lowest anchor, bottom of the workspace box): where the ground is when
the frame stands on z = 0, or the lowest part of a frame set up below it. A pose below it is
``below_floor``; a cable whose lowest point dips below the floor cannot hang as the
catenary says (it would lie on the ground): inverse kinematics calls such a pose
``infeasible`` with the reason ``cable_below_floor``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cdpr import catenary
from cdpr.forward import FKResult
from cdpr.geometry import ANCHOR_CLEARANCE
from cdpr.ik_result import IK_CABLE_COLUMNS, IKResult
from cdpr.platform.geometry import robot_geometry
from cdpr.platform.pose import attachment_points
from cdpr.robot import Robot
from cdpr.types import FloatArray

__all__ = [
    "FK_REASONS",
    "IK_REASONS",
    "fk_reasons",
    "floor_height",
    "floor_hint",
    "ik_reasons",
    "lowest_points",
    "split_sag",
    "unit_hints",
]

IK_REASONS = (
    "not_finite",
    "on_anchor",
    "singular",
    "outside_frame",
    "below_floor",
    "cable_below_floor",
    "outside_box",
    "tension_infeasible",
    "not_converged",
)
FK_REASONS = ("invalid_lengths", "lengths_cannot_reach", "not_converged", "below_floor")
# A batch with at least this share of its poses outside the frame gets a hint about units.
MOSTLY = 0.5


def floor_height(robot: Robot) -> float:
    """z of the floor, m: the robot's ``floor``; without one, min(0, the lowest anchor, the
    bottom of the workspace box)."""
    if robot.floor is not None:
        return robot.floor
    lowest = min(0.0, float(robot.anchors[:, 2].min()))
    if robot.workspace_box is not None:
        lowest = min(lowest, float(robot.workspace_box[0][2]))
    return lowest


def _tolerance(robot: Robot) -> float:
    return 1e-9 * (1.0 + float(np.abs(robot.anchors).max()))


def outside_frame(robot: Robot, poses: FloatArray) -> np.ndarray:
    """(n,) bool: outside the anchors' bounding box in x or y, or above the highest anchor."""
    low, high = robot.anchors.min(axis=0), robot.anchors.max(axis=0)
    tol = _tolerance(robot)
    with np.errstate(invalid="ignore"):
        out_xy = np.any((poses[:, :2] < low[:2] - tol) | (poses[:, :2] > high[:2] + tol), axis=1)
        return np.asarray(out_xy | (poses[:, 2] > high[2] + tol))


def outside_box(robot: Robot, poses: FloatArray) -> np.ndarray:
    if robot.workspace_box is None:
        return np.zeros(poses.shape[0], dtype=bool)
    low, high = robot.workspace_box
    tol = _tolerance(robot)
    with np.errstate(invalid="ignore"):
        position = poses[:, :3]  # a platform's pose: the box bounds its origin
        return np.asarray(np.any((position < low - tol) | (position > high + tol), axis=1))


def lowest_points(robot: Robot, result: IKResult) -> FloatArray:
    """(n, m) z of the lowest point of every cable, m (NaN where the pose is not ``ok``).

    Where the cable leaves its end B (P, or a platform's attachment point B_i) downward
    (V - w L0 < 0), its lowest point is between the ends, (T_B - H) / w below B (exact for an
    inextensible catenary, to the stretch for an elastic one); else it is B itself.
    """
    w = robot.weight_per_length
    Vb = result.vertical_force - w * result.cable_length
    if robot.platform is None:
        z = result.poses[:, 2:3]
    else:
        with np.errstate(invalid="ignore"):
            z = attachment_points(robot, result.poses)[:, :, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        dip = (result.tension_effector - result.horizontal_tension) / np.where(w > 0, w, np.inf)
        below = (Vb < 0) & (w > 0)
        low = np.where(below, z - dip, z)
    return np.where(np.isfinite(result.cable_length), low, np.nan)


def ik_reasons(
    robot: Robot, result: IKResult, *, floor: float | None = None
) -> tuple[IKResult, np.ndarray]:
    """The result with the poses below the floor, or whose cables dip below it, made
    ``infeasible`` (their rows NaN), and the reason of every pose: None where ``ok``, else one
    of :data:`IK_REASONS` (the first that applies, in that order). Poses below the floor are
    made ``infeasible`` only where it is declared (the robot's ``floor``, or ``floor``)."""
    n = result.poses.shape[0]
    reason = np.full(n, None, dtype=object)
    lowest = lowest_points(robot, result)
    declared = robot.floor is not None or floor is not None
    floor = floor_height(robot) if floor is None else floor
    with np.errstate(invalid="ignore"):
        dips = result.ok & np.any(lowest < floor - _tolerance(robot), axis=1)
        # Below a floor the robot declares, a pose cannot be; the derived floor (no `floor`
        # field) only names the reason of poses that are not ok anyway.
        sunk = declared & result.ok & (result.poses[:, 2] < floor - _tolerance(robot))
    cleared_rows = dips | sunk
    if np.any(cleared_rows):
        status = result.status.copy()
        status[cleared_rows] = "infeasible"
        cleared = {
            name: np.where(cleared_rows[:, None], np.nan, getattr(result, name))
            for name in IK_CABLE_COLUMNS
        }
        result = replace(
            result,
            status=status,
            residual_force=np.where(cleared_rows, np.nan, result.residual_force),
            residual_moment=np.where(cleared_rows, np.nan, result.residual_moment),
            **cleared,
        )
    if np.all(result.ok):
        return result, reason
    # Only the rows not ok are examined (usually few).
    rows = np.flatnonzero(~result.ok)
    poses = result.poses[rows]
    status = result.status[rows]
    k = rows.size
    finite = np.all(np.isfinite(poses), axis=1)
    safe = np.where(finite[:, None], poses, 0.0)
    chord = robot_geometry(robot, safe).chord_length
    everywhere = np.ones(k, dtype=bool)
    with np.errstate(invalid="ignore"):
        checks = (
            ("not_finite", status != "ok", ~finite),
            ("on_anchor", status == "invalid", np.any(chord <= ANCHOR_CLEARANCE, axis=1)),
            ("singular", status == "invalid", everywhere),
            ("outside_frame", everywhere, outside_frame(robot, safe)),
            ("below_floor", everywhere, safe[:, 2] < floor - _tolerance(robot)),
            ("cable_below_floor", dips[rows], everywhere),
            ("outside_box", status == "infeasible", outside_box(robot, safe)),
            ("tension_infeasible", status == "infeasible", everywhere),
            ("not_converged", status == "not_converged", everywhere),
        )
    picked = np.full(k, None, dtype=object)
    assigned = np.zeros(k, dtype=bool)
    for name, applies, condition in checks:
        pick = applies & condition & ~assigned
        picked[pick] = name
        assigned |= pick
    reason[rows] = picked
    return result, reason


def unit_hints(
    robot: Robot, poses: FloatArray, reason: np.ndarray, noun: str = "poses"
) -> list[str]:
    """Hints about a whole batch: most of it outside the frame (and whether it would fit in
    metres if it were in mm)."""
    n = poses.shape[0]
    outside = int(np.sum(reason == "outside_frame"))
    below = int(np.sum(reason == "below_floor"))
    hints = []
    if n and outside >= MOSTLY * n:
        low, high = robot.anchors.min(axis=0), robot.anchors.max(axis=0)
        scaled = np.where(np.isfinite(poses), poses / 1000.0, np.nan)
        fits = int(np.sum(~outside_frame(robot, scaled) & np.all(np.isfinite(scaled), axis=1)))
        guess = (
            f"; divided by 1000, {fits} of them would be inside: are they in mm?"
            if fits >= MOSTLY * outside
            else ""
        )
        hints.append(
            f"{outside} of {n} {noun} are outside the frame (the anchors span x "
            f"{low[0]:g}..{high[0]:g}, y {low[1]:g}..{high[1]:g}, z up to {high[2]:g} m){guess}"
        )
    tension = reason == "tension_infeasible"
    if n and int(np.sum(tension)) >= MOSTLY * n:
        low_t, high_t = (float(v) for v in robot.tension_limits)
        text = (
            f"{int(np.sum(tension))} of {n} {noun} are inside the frame but have no tensions "
            f"within the limits [{low_t:g}, {high_t:g}] N"
        )
        solved = np.array([r is None for r in reason.tolist()], dtype=bool)
        if np.any(solved) and np.max(poses[tension, 2]) < np.min(poses[solved, 2]):
            text += (
                f"; every solved one is higher (z >= {np.min(poses[solved, 2]):.3g} m): with a "
                "light end effector the lower limit keeps low poses out of reach"
            )
        hints.append(text)
    if below:
        hints.append(floor_hint(robot, below, n, noun))
    return hints


def floor_hint(robot: Robot, below: int, n: int, noun: str) -> str:
    """``below`` of the ``n`` poses are under the floor: where it is and where it comes from."""
    floor = floor_height(robot)
    source = (
        "the robot's `floor`"
        if robot.floor is not None
        else "no `floor` is set: min(0, the lowest anchor, the box's bottom)"
    )
    return (
        f"{below} of {n} {noun} are below the floor (z = {floor:g} m, {source}): the "
        "effector cannot be in the ground; are the z coordinates measured from another origin?"
    )


def fk_reasons(
    robot: Robot, result: FKResult, *, floor: float | None = None
) -> tuple[np.ndarray, list[str]]:
    """Per set of lengths: None where ``ok`` and above the floor, else one of
    :data:`FK_REASONS` (an ``ok`` set whose pose is below the floor keeps its status: that is
    where the lengths put the effector, were there no floor); and hints for the batch."""
    floor = floor_height(robot) if floor is None else floor
    n = result.poses.shape[0]
    reason = np.full(n, None, dtype=object)
    status = result.status
    reason[status == "invalid"] = "invalid_lengths"
    reason[status == "unreachable"] = "lengths_cannot_reach"
    reason[status == "not_converged"] = "not_converged"
    with np.errstate(invalid="ignore"):
        low = result.ok & (result.poses[:, 2] < floor - _tolerance(robot))
    reason[low] = "below_floor"
    hints = []
    anchors = robot.anchors
    span = float(np.max(np.linalg.norm(anchors[:, None, :] - anchors[None, :, :], axis=-1)))
    lengths = np.nanmax(result.cable_length, axis=1) if n else np.zeros(0)
    long = int(np.sum(lengths > 10.0 * (span + float(np.ptp(anchors[:, 2])) + 1.0)))
    if n and long >= MOSTLY * n:
        hints.append(
            f"{long} of {n} sets hold lengths over ten times the frame's size ({span:.3g} m "
            "between the farthest anchors): are they in mm?"
        )
    unreachable = int(np.sum(status == "unreachable"))
    if unreachable:
        hints.append(
            f"{unreachable} of {n} sets cannot reach: their inextensible cables are too short "
            "to meet at one point"
        )
    if n and int(np.sum(low)) >= MOSTLY * n:
        hints.append(
            f"{int(np.sum(low))} of {n} sets settle below the floor (z = {floor:g} m): the "
            "cables are longer than the frame allows"
        )
    return reason, hints


def split_sag(robot: Robot, result: IKResult) -> tuple[FloatArray, FloatArray]:
    """(elastic_stretch, sag_curve), (n, m) m: the cable's elastic elongation e (>= 0) and
    how much longer the hanging cable is than its chord, L0 + e - chord (>= 0). Their
    difference is the length change: ``sag_length = L0 - chord = sag_curve - elastic_stretch``.
    Zero stretch for inextensible cables; NaN where the pose is not ``ok``."""
    if not robot.is_elastic:
        stretch = np.where(np.isfinite(result.cable_length), 0.0, np.nan)
        return stretch, result.sag_length.copy()
    stretch = catenary.elastic_stretch(
        result.horizontal_tension,
        result.vertical_force,
        result.cable_length,
        robot.weight_per_length,
        robot.inverse_stiffness,
    )
    stretch = np.where(robot.inverse_stiffness > 0, stretch, 0.0)
    stretch = np.where(np.isfinite(result.cable_length), stretch, np.nan)
    return stretch, result.sag_length + stretch
