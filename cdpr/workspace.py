"""The wrench-feasible workspace: feasibility of points and sampling of training data.

A point is feasible when the chosen inverse kinematics solves it with status ``ok``: tensions
within the limits that hold the end effector (and, for ``statics="coupled"``, the catenary
tension limits). ``sample_workspace`` draws exactly n feasible points, reproducibly for a seed:
the seed paper's 3998 training and 1001 checking points are two such samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import qmc

from cdpr.geometry import as_poses, check_choice
from cdpr.robot import Robot
from cdpr.statics import IKResult, inverse_kinematics
from cdpr.types import FloatArray

SAMPLINGS = ("uniform", "grid", "sobol")
# Candidates are drawn in batches of at most this many poses (bounded memory).
BATCH = 65_536
# Give up when this many candidates per requested point have been tried.
MAX_TRIES_PER_POINT = 1000


@dataclass(frozen=True)
class WorkspaceSample:
    """n feasible points with their inverse kinematics.

    Attributes
    ----------
    points : (n, 3) array, m
    ik : IKResult
        All rows have status ``ok``.
    n_candidates : int
        How many candidate points were drawn up to the last one kept (for ``grid``, the nodes
        of the grid that was thinned).
    """

    points: FloatArray
    ik: IKResult
    n_candidates: int

    @property
    def acceptance(self) -> float:
        """Fraction of candidates that were feasible."""
        return self.points.shape[0] / max(self.n_candidates, 1)


def is_feasible(robot: Robot, points: ArrayLike, *, cable_model: str = "straight",
                tension_method: str = "lp", statics: str = "decoupled") -> np.ndarray:
    """(n,) bool: which points are solved with status ``ok``."""
    ik = inverse_kinematics(robot, points, cable_model=cable_model,
                            tension_method=tension_method, statics=statics)
    return ik.ok


def resolve_box(robot: Robot, box: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
    """The sampling box: ``box`` as ((3,), (3,)) or the robot's ``workspace_box``."""
    if box is None:
        if robot.workspace_box is None:
            raise ValueError("`box` is required when the robot has no `workspace_box`")
        return robot.workspace_box
    try:
        low, high = (np.asarray(b, dtype=np.float64) for b in box)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError("`box` must be a pair (min, max) of 3-vectors") from None
    if low.shape != (3,) or high.shape != (3,):
        raise ValueError("`box` must be a pair (min, max) of 3-vectors")
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))) or np.any(low >= high):
        raise ValueError("`box` must be finite with min < max on every axis")
    return low, high


def grid_points(box: tuple[ArrayLike, ArrayLike], shape: tuple[int, int, int]) -> FloatArray:
    """(nx ny nz, 3) points of a regular grid over the box, corners included."""
    low, high = (np.asarray(b, dtype=np.float64) for b in box)
    if len(shape) != 3 or any(int(s) < 1 for s in shape):
        raise ValueError(f"`shape` must be three counts >= 1, got {shape!r}")
    axes = [
        np.linspace(low[i], high[i], int(shape[i])) if int(shape[i]) > 1
        else np.array([0.5 * (low[i] + high[i])])
        for i in range(3)
    ]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def sample_workspace(
    robot: Robot,
    n: int,
    *,
    box: ArrayLike | None = None,
    sampling: str = "uniform",
    seed: int | None = None,
    cable_model: str = "catenary",
    tension_method: str = "lp",
    statics: str = "decoupled",
) -> WorkspaceSample:
    """Exactly ``n`` feasible points of the box with their inverse kinematics.

    Parameters
    ----------
    robot : Robot
    n : int
        Number of feasible points, >= 1.
    box : ((3,), (3,)) arrays, m, optional
        Defaults to the robot's ``workspace_box``.
    sampling : {"uniform", "grid", "sobol"}
        ``uniform``: independent uniform draws; ``sobol``: a scrambled Sobol sequence; ``grid``:
        the coarsest regular grid with at least n feasible nodes, thinned evenly to n.
    seed : int, optional
        Same seed and arguments, same points.
    cable_model, tension_method, statics
        As in :func:`cdpr.statics.inverse_kinematics`.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"`n` must be an integer >= 1, got {n!r}")
    check_choice("sampling", sampling, SAMPLINGS)
    low, high = resolve_box(robot, box)

    def solve(points: FloatArray) -> IKResult:
        return inverse_kinematics(robot, points, cable_model=cable_model,
                                  tension_method=tension_method, statics=statics)

    if sampling == "grid":
        return _grid_sample(robot, int(n), low, high, solve)
    if sampling == "uniform":
        rng = np.random.default_rng(seed)

        def draw(count: int) -> FloatArray:
            return rng.uniform(low, high, size=(count, 3))
    else:
        sobol = qmc.Sobol(d=3, scramble=True, seed=seed)

        def draw(count: int) -> FloatArray:
            # Sobol points keep their balance in blocks of a power of two.
            return qmc.scale(sobol.random(1 << int(np.ceil(np.log2(count)))), low, high)

    kept: list[IKResult] = []
    found = 0
    tried = 0
    batch = min(BATCH, max(64, int(1.3 * n)))
    while found < n:
        if tried >= MAX_TRIES_PER_POINT * n:
            raise ValueError(
                f"`box` holds too few feasible points: {found} of {tried} candidates were feasible"
            )
        candidates = draw(batch)
        ik = solve(candidates)
        ok = np.flatnonzero(ik.ok)[: n - found]
        filled = found + ok.size == n
        # Count the candidates looked at: up to the last one kept once the sample is full.
        tried += int(ok[-1]) + 1 if filled else candidates.shape[0]
        if ok.size:
            kept.append(ik.take(ok))
            found += ok.size
        # Aim the next batch at what is still missing, at the acceptance seen so far.
        acceptance = max(found / tried, 1e-3)
        batch = int(min(BATCH, max(64, 1.2 * (n - found) / acceptance)))
    result = IKResult.concatenate(kept)
    return WorkspaceSample(points=result.poses, ik=result, n_candidates=tried)


def _grid_sample(robot: Robot, n: int, low: FloatArray, high: FloatArray, solve) -> WorkspaceSample:
    extent = high - low
    tried = 0
    per_axis = extent / np.cbrt(np.prod(extent) / n)  # about n nodes in all
    for _ in range(40):
        shape = tuple(int(max(2, np.ceil(v))) for v in per_axis)
        points = as_poses(grid_points((low, high), shape))  # type: ignore[arg-type]
        ik = solve(points)
        tried += points.shape[0]
        ok = np.flatnonzero(ik.ok)
        if ok.size >= n:
            chosen = ok[np.round(np.linspace(0, ok.size - 1, n)).astype(int)]
            result = ik.take(chosen)
            return WorkspaceSample(points=result.poses, ik=result, n_candidates=tried)
        per_axis = per_axis * 1.26  # about twice the nodes
    raise ValueError("`box` holds too few feasible grid points")
