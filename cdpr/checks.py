"""Plausibility of a robot against physics: what cannot be (errors) and what is merely unusual
(warnings), as structured findings naming the field, for the service to answer 422 or warn.

The checks (docs/physics.md, "Plausibility checks"):

errors
    ``cable.linear_density`` (or ``cable_overrides[i]``): the least tension that holds the cable's
    own weight across its span exceeds tau_max. A cable of weight w per length hanging across a
    level span d needs at least ``CATENARY_MIN_PEAK * w d`` at its ends (the catenary of least
    peak tension, H cosh(w d / 2H) minimised over H); the span is the horizontal distance from
    the anchor to the anchors' centre, where the cables meet.
    ``end_effector_mass``: the load exceeds what every cable at tau_max could hold pulling
    straight up, m tau_max.
    ``workspace_box``: a corner outside the frame, the anchors' bounding box in x and y, or above
    the highest anchor (no cable pulls upward from there).
warnings
    ``anchors``: they span more than ``MM_SPAN`` m (in mm?).
    ``tension_limits``: on a small grid of the workspace box (``FEASIBILITY_GRID`` per axis,
    decoupled catenary statics) less than half of the poses are feasible: the fraction, and the
    height below which none is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics

__all__ = [
    "CATENARY_MIN_PEAK",
    "FEASIBILITY_GRID",
    "MM_SPAN",
    "Finding",
    "check_robot",
    "feasible_fraction",
]

# min over u of cosh(u) / (2 u), at u = 1.19968: the least peak tension of a level catenary
# across span d is this times w d.
CATENARY_MIN_PEAK = 0.75443978
# Anchors farther apart than this, m, look like millimetres (the largest cable robots, stadium
# cameras, span a few hundred metres).
MM_SPAN = 1000.0
FEASIBILITY_GRID = 7
MOSTLY_INFEASIBLE = 0.5

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Finding:
    """One check that did not pass.

    Attributes
    ----------
    severity : {"error", "warning"}
        ``error``: the robot cannot be; ``warning``: unusual, probably a mistake.
    field : tuple of str and int
        The path of the field in the robot's description (``("cable", "linear_density")``).
    code : str
        A stable name of the check (``cable_too_heavy``, ``box_outside_frame``, …).
    message : str
        What is wrong, with the numbers.
    """

    severity: Severity
    field: tuple[str | int, ...]
    code: str
    message: str


def _centre_spans(robot: Robot) -> np.ndarray:
    """(m,) horizontal distance of every anchor to the anchors' centre, m."""
    anchors = robot.anchors
    centre = anchors[:, :2].mean(axis=0)
    return np.asarray(np.linalg.norm(anchors[:, :2] - centre, axis=1))


def _frame_span(robot: Robot) -> float:
    anchors = robot.anchors
    return float(np.max(np.linalg.norm(anchors[:, None, :] - anchors[None, :, :], axis=-1)))


def _cable_findings(robot: Robot, mm_hint: str) -> list[Finding]:
    findings = []
    high = float(robot.tension_limits[1])
    spans = _centre_spans(robot)
    w = robot.weight_per_length
    needed = CATENARY_MIN_PEAK * w * spans
    reported: set[tuple[str | int, ...]] = set()
    for i in np.flatnonzero(needed > high):
        overridden = robot.cable_overrides is not None and robot.cable_overrides[i] is not None
        field: tuple[str | int, ...] = (
            ("cable_overrides", int(i), "linear_density")
            if overridden
            else ("cable", "linear_density")
        )
        if field in reported:
            continue
        reported.add(field)
        findings.append(
            Finding(
                "error",
                field,
                "cable_too_heavy",
                f"a cable of {robot.linear_density[i]:g} kg/m across its span of "
                f"{spans[i]:.3g} m (anchor {int(i)} to the anchors' centre) needs at least "
                f"{needed[i]:.4g} N to hold its own weight, above tau_max = {high:g} N "
                f"(`tension_limits[1]`):{mm_hint or ' is the density in g/m?'}",
            )
        )
    return findings


def _box_findings(robot: Robot) -> list[Finding]:
    if robot.workspace_box is None:
        return []
    low, high = robot.workspace_box
    anchors = robot.anchors
    frame_low, frame_high = anchors.min(axis=0), anchors.max(axis=0)
    tolerance = 1e-6 * (1.0 + float(np.max(np.abs(anchors))))
    findings = []
    for corner, name in ((low, "min"), (high, "max")):
        out = [
            f"{axis} = {corner[k]:g}"
            for k, axis in enumerate("xy")
            if corner[k] < frame_low[k] - tolerance or corner[k] > frame_high[k] + tolerance
        ]
        if name == "max" and corner[2] > frame_high[2] + tolerance:
            out.append(f"z = {corner[2]:g} above the highest anchor ({frame_high[2]:g})")
        if out:
            findings.append(
                Finding(
                    "error",
                    ("workspace_box", name),
                    "box_outside_frame",
                    f"the workspace box's {name} corner lies outside the frame ({', '.join(out)};"
                    f" the anchors span x {frame_low[0]:g}..{frame_high[0]:g}, "
                    f"y {frame_low[1]:g}..{frame_high[1]:g}, z up to {frame_high[2]:g} m)",
                )
            )
    return findings


def _mass_findings(robot: Robot) -> list[Finding]:
    load = float(np.linalg.norm(robot.wrench))
    most = robot.n_cables * float(robot.tension_limits[1])
    if load <= most:
        return []
    return [
        Finding(
            "error",
            ("end_effector_mass",),
            "load_too_heavy",
            f"the load of {load:.4g} N (mass {robot.end_effector_mass:g} kg with the external "
            f"force) exceeds what {robot.n_cables} cables at tau_max = "
            f"{float(robot.tension_limits[1]):g} N can hold ({most:.4g} N): is the mass in g?",
        )
    ]


def feasible_fraction(
    robot: Robot, points: int = FEASIBILITY_GRID
) -> tuple[float, float | None, float | None]:
    """On a ``points``^3 grid of the workspace box, decoupled catenary statics: the fraction of
    feasible poses, the height of the lowest layer holding a feasible one (None: none) and of
    the layer below it (None: there is none). The box is required."""
    assert robot.workspace_box is not None
    low, high = robot.workspace_box
    axes = [np.linspace(low[k], high[k], points) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    with np.errstate(all="ignore"):
        ok = inverse_kinematics(robot, grid).ok
    layers = ok.reshape(points, points, points).any(axis=(0, 1))
    first = int(np.argmax(layers))
    lowest = float(axes[2][first]) if layers.any() else None
    below = float(axes[2][first - 1]) if layers.any() and first > 0 else None
    return float(ok.mean()), lowest, below


def _feasibility_findings(robot: Robot) -> list[Finding]:
    if robot.workspace_box is None:
        return []
    fraction, lowest, below = feasible_fraction(robot)
    if fraction >= MOSTLY_INFEASIBLE:
        return []
    low, high = (float(v) for v in robot.tension_limits)
    if lowest is None:
        where = "no pose of the box is feasible"
    elif below is None:
        where = f"the lowest feasible poses are at z = {lowest:.3g} m"
    else:
        where = (
            f"nothing below z = {lowest:.3g} m is feasible (no grid pose at z = {below:.3g} m "
            "or lower)"
        )
    return [
        Finding(
            "warning",
            ("tension_limits",),
            "mostly_infeasible",
            f"with tension limits [{low:g}, {high:g}] N only {100 * fraction:.0f} % of a "
            f"{FEASIBILITY_GRID}^3 grid of the workspace box is feasible (decoupled catenary "
            f"statics) and {where}; a lower tau_min, a smaller box or a heavier end effector "
            "widens the workspace",
        )
    ]


def check_robot(robot: Robot) -> list[Finding]:
    """Every finding of the plausibility checks for ``robot`` (module docstring), errors first.

    The feasibility sample (a few hundred poses) runs only when there is no error.
    """
    span = _frame_span(robot)
    mm = span > MM_SPAN
    mm_hint = f" the anchors span {span:.4g} m: are they in mm?" if mm else ""
    errors = _cable_findings(robot, mm_hint) + _mass_findings(robot) + _box_findings(robot)
    warnings: list[Finding] = []
    if mm:
        warnings.append(
            Finding(
                "warning",
                ("anchors",),
                "anchors_in_mm",
                f"the anchors span {span:.4g} m; coordinates are in metres: are they in mm?",
            )
        )
    if not errors:
        warnings += _feasibility_findings(robot)
    return errors + warnings
