"""The wrench-feasible workspace: feasibility of points, and samples of feasible points.

A point is feasible when the chosen inverse kinematics solves it with status ``ok``: tensions
within the limits that hold the end effector (and, for ``statics="coupled"``, the catenary
tension limits). ``sample_workspace`` draws exactly n feasible points, reproducibly for a seed,
with the core's one sampler (:mod:`cdpr.sampling`): the seed paper's 3998 training and 1001
checking points are two such samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cdpr import grid
from cdpr.grid import grid_points
from cdpr.platform.orientations import resolve_orientation, with_orientation
from cdpr.robot import Robot
from cdpr.sampling import (
    BATCH,
    SAMPLINGS,
    Progress,
    SampleChunk,
    feasible_chunks,
    resolve_box,
)
from cdpr.statics import IK_FIELDS, IKResult, inverse_kinematics
from cdpr.types import FloatArray

__all__ = [
    "BATCH",
    "SAMPLINGS",
    "GridProbe",
    "SampleChunk",
    "WorkspaceSample",
    "feasible_chunks",
    "grid_points",
    "is_feasible",
    "probe_grid",
    "resolve_box",
    "sample_workspace",
]


@dataclass(frozen=True)
class WorkspaceSample:
    """n feasible points with their inverse kinematics.

    Attributes
    ----------
    points : (n, 3) array, m ((n, 6), m and rad, for a platform robot)
    ik : IKResult
        All rows have status ``ok``.
    n_candidates : int
        How many candidate points were drawn up to the last one kept (for ``grid``, the nodes
        of every grid solved).
    """

    points: FloatArray
    ik: IKResult
    n_candidates: int

    @property
    def acceptance(self) -> float:
        """Fraction of candidates that were feasible."""
        return self.points.shape[0] / max(self.n_candidates, 1)


def is_feasible(
    robot: Robot,
    points: ArrayLike,
    *,
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
    orientation: ArrayLike | None = None,
) -> np.ndarray:
    """(n,) bool: which points are solved with status ``ok``.

    The methods are those of :func:`cdpr.statics.inverse_kinematics`, with its defaults
    (``catenary``, ``lp``, ``decoupled``): the wrench-feasible workspace of the sagging cables.
    ``orientation`` (roll, pitch, yaw, rad; platform robots only, default zero) holds the
    platform at one orientation for (n, 3) points: the constant-orientation workspace.
    """
    angles = resolve_orientation(robot, orientation)
    ik = inverse_kinematics(
        robot,
        with_orientation(points, angles),
        cable_model=cable_model,
        tension_method=tension_method,
        statics=statics,
    )
    return ik.ok


def sample_workspace(
    robot: Robot,
    n: int,
    *,
    box: ArrayLike | None = None,
    sampling: str = "uniform",
    seed: int | None = None,
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
    progress: Progress | None = None,
    orientation_box: ArrayLike | None = None,
) -> WorkspaceSample:
    """Exactly ``n`` feasible points of the box with their inverse kinematics.

    The chunks of :func:`cdpr.sampling.feasible_chunks` (every IK field), collected; the
    arguments are its arguments: the box (default the robot's ``workspace_box``), ``sampling``
    (``uniform``, ``sobol`` or ``grid``), ``seed`` (same seed and arguments, same points), the
    IK methods (defaults ``catenary``, ``lp``, ``decoupled``), ``progress(found,
    fraction)`` and a platform's ``orientation_box`` (default zero orientation). A ValueError
    names a bad argument, or says how many candidates were tried in
    a box with too few feasible points.
    """
    parts: dict[str, list[np.ndarray]] = {name: [] for name in IK_FIELDS}
    candidates = 0
    for chunk in feasible_chunks(
        robot,
        n,
        box=box,
        sampling=sampling,
        seed=seed,
        cable_model=cable_model,
        tension_method=tension_method,
        statics=statics,
        progress=progress,
        orientation_box=orientation_box,
    ):
        for name, rows in chunk.columns.items():
            parts[name].append(rows)
        candidates = chunk.candidates
    result = IKResult(**{name: np.concatenate(rows) for name, rows in parts.items()})
    return WorkspaceSample(points=result.poses, ik=result, n_candidates=candidates)


@dataclass(frozen=True)
class GridProbe:
    """A probe grid of about :data:`cdpr.grid.PROBE_NODES` nodes of a box, solved.

    Attributes
    ----------
    n : int
        Feasible points asked for.
    nodes, feasible : int
        The probe's nodes, and how many are feasible.
    cap : int
        The most nodes a grid for n points may have (``grid.cap(n)``).
    """

    n: int
    nodes: int
    feasible: int
    cap: int

    @property
    def may_suffice(self) -> bool:
        """Whether the largest grid allowed may hold n feasible nodes, with a margin: 3 more
        feasible nodes than the probe found, so that a small feasible pocket the probe
        missed is not refused."""
        return (self.feasible + 3) * self.cap >= self.n * self.nodes


def probe_grid(
    robot: Robot,
    n: int,
    *,
    box: ArrayLike | None = None,
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
    orientation: ArrayLike | None = None,
) -> GridProbe:
    """Solve a probe grid of the box, to judge before sampling whether ``sampling="grid"`` can
    find n feasible points within the cap (:attr:`GridProbe.may_suffice`). Arguments as in
    :func:`feasible_chunks`, and ``orientation`` as in :func:`is_feasible`."""
    low, high = resolve_box(robot, box)
    shape = grid.shape_for(high - low, grid.PROBE_NODES)
    nodes = math.prod(shape)
    probe = grid.nodes(grid.axes(low, high, shape), shape, 0, nodes)
    feasible = is_feasible(
        robot,
        probe,
        cable_model=cable_model,
        tension_method=tension_method,
        statics=statics,
        orientation=orientation,
    )
    return GridProbe(n=int(n), nodes=nodes, feasible=int(feasible.sum()), cap=grid.cap(int(n)))
