"""Hypothesis strategies for random robots and poses, shared by the core's tests.

Geometry: m (3 to 8) anchors spread around a vertical axis (angles jittered around equal spacing,
so no two anchors coincide), at radii and heights that put them around and above the sampled box,
some even below its top. Everything is scaled by a random size. Masses, densities, stiffnesses,
tension limits and an optional external force are random too.
"""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import note, settings
from hypothesis import strategies as st

from cdpr.robot import Cable, Robot

# CI runs the same examples every time (derandomised, no example database), so that a green main
# stays green; development runs explore new random examples and remember failing ones. Set
# HYPOTHESIS_PROFILE=explore in CI to explore there too.
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile(
    os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "explore")
)

# The sampling box of a random robot, before scaling by its size: x, y in [-0.8, 0.8], z in [0, 1].
BOX_HALF_WIDTH = 0.8
BOX_HEIGHT = 1.0


def _floats(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


@st.composite
def cables(draw: st.DrawFn, *, elastic: bool | None = None, massless: bool | None = None) -> Cable:
    if massless is None:
        density = draw(st.one_of(st.just(0.0), _floats(0.01, 1.0)))
    elif massless:
        density = 0.0
    else:
        density = draw(_floats(0.01, 1.0))
    is_elastic = draw(st.booleans()) if elastic is None else elastic
    stiffness = 10.0 ** draw(_floats(5.0, 9.0)) if is_elastic else None
    return Cable(linear_density=density, axial_stiffness=stiffness)


@st.composite
def robots(
    draw: st.DrawFn,
    *,
    min_cables: int = 3,
    max_cables: int = 8,
    elastic: bool | None = None,
    massless: bool | None = False,
    overrides: bool = True,
) -> Robot:
    """A random valid robot; ``massless=None`` lets the density be 0 or positive."""
    m = draw(st.integers(min_cables, max_cables))
    size = draw(_floats(1.0, 5.0))
    theta0 = draw(_floats(0.0, 2 * math.pi))
    jitter = draw(st.lists(_floats(-0.35, 0.35), min_size=m, max_size=m))
    radii = draw(st.lists(_floats(1.25, 4.0), min_size=m, max_size=m))
    heights = draw(st.lists(_floats(0.3, 3.0), min_size=m, max_size=m))
    anchors = []
    for i in range(m):
        angle = theta0 + (i + jitter[i]) * 2 * math.pi / m
        anchors.append(
            (
                size * radii[i] * math.cos(angle),
                size * radii[i] * math.sin(angle),
                size * heights[i],
            )
        )
    mass = draw(_floats(1.0, 200.0))
    gravity = 9.80665
    weight = mass * gravity
    lower = draw(_floats(0.0, 0.3)) * weight
    upper = lower + draw(_floats(0.5, 5.0)) * weight
    force = (0.0, 0.0, 0.0)
    if draw(st.booleans()):
        force = tuple(draw(st.lists(_floats(-0.2, 0.2), min_size=3, max_size=3)))
        force = tuple(f * weight for f in force)
    cable = draw(cables(elastic=elastic, massless=massless))
    per_cable = None
    if overrides and draw(st.booleans()):
        per_cable = tuple(
            draw(st.one_of(st.none(), cables(elastic=elastic, massless=massless))) for _ in range(m)
        )
    half = BOX_HALF_WIDTH * size
    robot = Robot(
        anchors=anchors,
        cable=cable,
        cable_overrides=per_cable,
        tension_limits=(lower, upper),
        end_effector_mass=mass,
        external_force=force,
        gravity=gravity,
        workspace_box=((-half, -half, 0.0), (half, half, BOX_HEIGHT * size)),
        name="random",
    )
    # this hypothesis prints empty argument values in its failure report: say them here
    note(f"robot = Robot.from_dict({robot.to_dict()!r})")
    return robot


@st.composite
def poses_in_box(
    draw: st.DrawFn, robot: Robot, *, min_poses: int = 1, max_poses: int = 6
) -> np.ndarray:
    """(n, 3) points in the robot's workspace box (which may lie partly outside its workspace)."""
    assert robot.workspace_box is not None
    low, high = robot.workspace_box
    n = draw(st.integers(min_poses, max_poses))
    unit = draw(
        st.lists(
            st.tuples(_floats(0.0, 1.0), _floats(0.0, 1.0), _floats(0.0, 1.0)),
            min_size=n,
            max_size=n,
        )
    )
    poses = low + np.array(unit, dtype=float).reshape(n, 3) * (high - low)
    note(f"poses = np.array({poses.tolist()!r})")
    return poses


@st.composite
def robot_and_poses(
    draw: st.DrawFn, *, max_poses: int = 6, **robot_options: object
) -> tuple[Robot, np.ndarray]:
    robot = draw(robots(**robot_options))  # type: ignore[arg-type]
    poses = draw(poses_in_box(robot, max_poses=max_poses))
    # add the point below the anchors' centroid: usually inside the wrench-feasible workspace
    centroid = np.asarray(robot.anchors).mean(axis=0)
    low, high = robot.workspace_box  # type: ignore[misc]
    inner = np.clip(np.array([centroid[0], centroid[1], (low[2] + high[2]) / 2]), low, high)
    note(f"appended pose = {inner.tolist()!r}")
    return robot, np.vstack([poses, inner])
