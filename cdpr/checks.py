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
    ``tension_limits``: on a small grid (``FEASIBILITY_GRID`` per axis, decoupled catenary
    statics, the floor applied) of the workspace box, or without one of the region under the
    anchors down to the floor, less than half of the poses are feasible: the fraction, the
    height below which none is, and which limit keeps the others out (tau_min, tau_max, the
    floor).
    ``workspace_box.min``: the box reaches below the robot's ``floor``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from cdpr.reasons import floor_height, ik_reasons
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.types import FloatArray

__all__ = [
    "CATENARY_MIN_PEAK",
    "FEASIBILITY_GRID",
    "MM_SPAN",
    "Feasibility",
    "Finding",
    "check_robot",
    "feasibility",
    "feasible_fraction",
    "sample_region",
]

# min over u of cosh(u) / (2 u), at u = 1.19968: the least peak tension of a level catenary
# across span d is this times w d.
CATENARY_MIN_PEAK = 0.75443978
# Anchors farther apart than this, m, look like millimetres (the largest cable robots, stadium
# cameras, span a few hundred metres).
MM_SPAN = 1000.0
FEASIBILITY_GRID = 7
# Which limit binds: the infeasible poses solved again with tau_min this many times smaller,
# or tau_max this many times larger.
RELAXED_MIN = 0.01
RELAXED_MAX = 1000.0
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


@dataclass(frozen=True)
class Feasibility:
    """The feasibility sample of :func:`feasibility`.

    Attributes
    ----------
    fraction : float
        Share of the grid's poses that are feasible (``ok`` after the floor, ``cdpr.reasons``).
    lowest, below : float or None, m
        z of the lowest layer holding a feasible pose (None: none) and of the layer under it
        (None: there is none).
    region : ((3,), (3,)) arrays, m
        The box sampled; ``source`` says whether it is the ``workspace_box`` or the region
        under the ``anchors`` (no box).
    infeasible : int
        Grid poses that are not feasible.
    binding : dict of str to int
        Of those, how many each limit keeps out: ``tau_min`` (solved with a hundredth of it),
        ``tau_max`` (solved with a thousand times it), ``cable_below_floor`` (a cable would dip
        below the floor), ``below_floor`` (the pose is), ``other`` (none of these alone).
    tau_min_then_below_floor : int
        Of the ``tau_min`` ones, how many would then have a cable dipping below the floor.
    """

    fraction: float
    lowest: float | None
    below: float | None
    region: tuple[FloatArray, FloatArray]
    source: Literal["workspace_box", "anchors"]
    infeasible: int
    binding: dict[str, int]
    tau_min_then_below_floor: int


def sample_region(
    robot: Robot,
) -> tuple[FloatArray, FloatArray, Literal["workspace_box", "anchors"]]:
    """The box the feasibility sample covers: the workspace box; without one, the anchors' x-y
    bounding box from the floor (``cdpr.reasons.floor_height``) up to the lowest anchor (down
    from it by the footprint's smaller side where the lowest anchor is on the floor)."""
    if robot.workspace_box is not None:
        low, high = robot.workspace_box
        return low, high, "workspace_box"
    anchors = robot.anchors
    low_xy, high_xy = anchors[:, :2].min(axis=0), anchors[:, :2].max(axis=0)
    top = float(anchors[:, 2].min())
    bottom = floor_height(robot)
    if top - bottom < 1e-3 * (1.0 + _frame_span(robot)):
        bottom = top - max(float(np.min(high_xy - low_xy)), 1e-3)
    return np.array([*low_xy, bottom]), np.array([*high_xy, top]), "anchors"


def _grid_axes(low: FloatArray, high: FloatArray, points: int, corners: bool) -> list[FloatArray]:
    if corners:
        return [np.linspace(low[k], high[k], points) for k in range(3)]
    # Cell centres: never on the frame's edges (where no cable can pull inward, so that no
    # tension >= tau_min > 0 balances), on the floor nor at the anchors' height.
    return [low[k] + (np.arange(points) + 0.5) / points * (high[k] - low[k]) for k in range(3)]


def _ok(robot: Robot, grid: FloatArray) -> tuple[np.ndarray, np.ndarray]:
    """(ok, reason) of every grid pose, decoupled catenary statics, the floor applied."""
    with np.errstate(all="ignore"):
        result, reason = ik_reasons(robot, inverse_kinematics(robot, grid))
    return result.ok, reason


def feasibility(robot: Robot, points: int = FEASIBILITY_GRID) -> Feasibility:
    """On a ``points``^3 grid of :func:`sample_region` (the box's corners included; without a
    box, the centres of its cells), decoupled catenary statics with the floor: the feasible
    share, the lowest feasible layer, and which limit keeps the other poses out (the
    tension-infeasible ones solved again with tau_min times ``RELAXED_MIN``, and with tau_max
    times ``RELAXED_MAX``)."""
    low, high, source = sample_region(robot)
    axes = _grid_axes(low, high, points, corners=source == "workspace_box")
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    ok, reason = _ok(robot, grid)
    layers = ok.reshape(points, points, points).any(axis=(0, 1))
    first = int(np.argmax(layers))
    tension = reason == "tension_infeasible"
    tau_min, tau_max = (float(v) for v in robot.tension_limits)
    without_min = without_max = then_dips = np.zeros(0, dtype=bool)
    if np.any(tension):
        rows = grid[tension]
        # tau_min = 0 leaves a slack cable that no catenary solves: a hundredth stands in.
        slacker = robot.with_changes(tension_limits=[RELAXED_MIN * tau_min, tau_max])
        stronger = robot.with_changes(tension_limits=[tau_min, RELAXED_MAX * tau_max])
        with np.errstate(all="ignore"):
            relaxed = inverse_kinematics(slacker, rows)
            without_min = relaxed.ok
            then_dips = without_min & ~ik_reasons(slacker, relaxed)[0].ok
            without_max = inverse_kinematics(stronger, rows).ok & ~without_min
    infeasible = int(np.sum(~ok))
    binding = {
        "tau_min": int(np.sum(without_min)),
        "tau_max": int(np.sum(without_max)),
        "cable_below_floor": int(np.sum(reason == "cable_below_floor")),
        "below_floor": int(np.sum(reason == "below_floor")),
    }
    binding["other"] = infeasible - sum(binding.values())
    return Feasibility(
        fraction=float(ok.mean()),
        lowest=float(axes[2][first]) if layers.any() else None,
        below=float(axes[2][first - 1]) if layers.any() and first > 0 else None,
        region=(low, high),
        source=source,
        infeasible=infeasible,
        binding=binding,
        tau_min_then_below_floor=int(np.sum(then_dips)),
    )


def feasible_fraction(
    robot: Robot, points: int = FEASIBILITY_GRID
) -> tuple[float, float | None, float | None]:
    """:func:`feasibility`'s fraction, lowest feasible layer and the layer under it."""
    found = feasibility(robot, points)
    return found.fraction, found.lowest, found.below


def _binding_text(robot: Robot, found: Feasibility) -> str:
    """Which limit keeps the infeasible poses out, the largest count first, with remedies."""
    tau_min, tau_max = (float(v) for v in robot.tension_limits)
    load = float(np.linalg.norm(robot.wrench))
    floor = f"the floor (z = {floor_height(robot):g} m)"
    sagging = found.tau_min_then_below_floor
    then = (
        f", though at {sagging} of them a cable would then dip below {floor}: a heavier end "
        "effector or a lighter cable"
        if sagging
        else ""
    )
    remedies = {
        "tau_min": f"tau_min binds (solved with tau_min = {RELAXED_MIN * tau_min:g} N): the "
        f"{load:.4g} N load cannot pull {robot.n_cables} cables to {tau_min:g} N there; a lower "
        f"tau_min or a heavier end effector{then}",
        "tau_max": f"tau_max binds (solved with tau_max = {RELAXED_MAX * tau_max:g} N): a "
        "higher tau_max or a lighter end effector",
        "cable_below_floor": f"a cable would dip below {floor}: a higher tau_min keeps the "
        "cables tauter",
        "below_floor": f"the pose is below {floor}",
        "other": "neither limit alone keeps them out",
    }
    counts = sorted(((n, name) for name, n in found.binding.items() if n), reverse=True)
    return "; ".join(
        f"at {n} of the {found.infeasible} infeasible poses {remedies[name]}" for n, name in counts
    )


def _feasibility_findings(robot: Robot) -> list[Finding]:
    found = feasibility(robot)
    if found.fraction >= MOSTLY_INFEASIBLE:
        return []
    low, high = (float(v) for v in robot.tension_limits)
    lowest, below = found.lowest, found.below
    if lowest is None:
        where = "no pose of it is feasible"
    elif below is None:
        where = f"the lowest feasible poses are at z = {lowest:.3g} m"
    else:
        where = (
            f"nothing below z = {lowest:.3g} m is feasible (no grid pose at z = {below:.3g} m "
            "or lower)"
        )
    if found.source == "workspace_box":
        region = f"a {FEASIBILITY_GRID}^3 grid of the workspace box"
    else:
        a, b = found.region
        region = (
            f"a {FEASIBILITY_GRID}^3 grid under the anchors (no `workspace_box` is set: x "
            f"{a[0]:g}..{b[0]:g}, y {a[1]:g}..{b[1]:g}, z {a[2]:g}..{b[2]:g} m)"
        )
    return [
        Finding(
            "warning",
            ("tension_limits",),
            "mostly_infeasible",
            f"with tension limits [{low:g}, {high:g}] N only {100 * found.fraction:.0f} % of "
            f"{region} is feasible (decoupled catenary statics) and {where}; "
            f"{_binding_text(robot, found)}",
        )
    ]


def _floor_findings(robot: Robot) -> list[Finding]:
    if robot.floor is None or robot.workspace_box is None:
        return []
    bottom = float(robot.workspace_box[0][2])
    if bottom >= robot.floor:
        return []
    return [
        Finding(
            "warning",
            ("workspace_box", "min"),
            "box_below_floor",
            f"the workspace box reaches z = {bottom:g} m, below the floor (z = "
            f"{robot.floor:g} m): its poses under the floor are infeasible (`below_floor`); "
            "raise the box's bottom, or lower the `floor`",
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
    warnings += _floor_findings(robot)
    if not errors:
        warnings += _feasibility_findings(robot)
    return errors + warnings
