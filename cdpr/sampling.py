"""The one feasible-point sampler of the core: exactly n feasible points of a box, chunk by chunk.

Candidates come from one seeded stream (uniform draws or one scrambled Sobol sequence) in
batches of at most :data:`BATCH` poses, each batch solved in one vectorised core call; the
feasible ones (status ``ok``) are kept in order until n are found, and handed out batch by batch.
``grid`` sampling solves regular grids of the box instead (:mod:`cdpr.grid`: a thin axis gets two
nodes, at most ``grid.cap(n)`` nodes), made batch by batch from node indices, never whole. Batch
sizes and grids depend only on the arguments and the counts seen so far, so the same arguments
and seed give the same points. :func:`cdpr.workspace.sample_workspace` collects the chunks; the
service's dataset job stores them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cdpr import grid
from cdpr.geometry import check_choice
from cdpr.options import IKOptions
from cdpr.platform.orientations import resolve_orientation_box, with_orientation
from cdpr.robot import Robot
from cdpr.statics import IK_FIELDS, IKResult, inverse_kinematics
from cdpr.types import FloatArray

SAMPLINGS = ("uniform", "grid", "sobol")
BATCH = 65_536  # candidate poses per core call (a power of two, for Sobol's balance)
MIN_ACCEPTANCE = 1e-3  # give up on a box where fewer candidates than this are feasible ...
MIN_TRIED = 100_000  # ... once this many have been tried
GRID_ATTEMPTS = 12
GRID_KEEP = 4  # a grid pass holds at most this many feasible nodes per point asked for
GRID_MARGIN = 1.05**3  # a refined grid aims at this many times the nodes needed

Progress = Callable[[int, float], None]
Solve = Callable[[FloatArray], IKResult]


@dataclass(frozen=True)
class SampleChunk:
    """Consecutive feasible points of a sample, in the sample's order.

    Attributes
    ----------
    columns : dict of str to array
        The :class:`~cdpr.statics.IKResult` fields asked for (always ``poses``, (k, 3) m, or
        (k, 6) m and rad for a platform robot), one
        row per point; every point's status is ``ok``.
    candidates : int
        Candidates drawn up to this chunk's last point (for ``grid``, the nodes solved).
    solved : int
        Candidates solved so far (whole batches): the sample's cost.
    """

    columns: dict[str, np.ndarray]
    candidates: int
    solved: int

    @property
    def points(self) -> FloatArray:
        """(k, 3) m."""
        return self.columns["poses"]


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


def feasible_chunks(
    robot: Robot,
    n: int,
    *,
    box: ArrayLike | None = None,
    sampling: str = "uniform",
    seed: int | None = None,
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
    fields: Collection[str] | None = None,
    progress: Progress | None = None,
    batch: int = BATCH,
    orientation_box: ArrayLike | None = None,
) -> Iterator[SampleChunk]:
    """Exactly ``n`` feasible points of the box, chunk by chunk (memory: a batch, not the sample).

    The arguments are checked at the call, before the first chunk.

    Parameters
    ----------
    robot : Robot
    n : int
        Number of feasible points, >= 1.
    box : ((3,), (3,)) arrays, m, optional
        Defaults to the robot's ``workspace_box``.
    sampling : {"uniform", "grid", "sobol"}
        ``uniform``: independent uniform draws; ``sobol``: one scrambled Sobol sequence; both
        keep the first n feasible candidates of their stream. ``grid``: the coarsest regular
        grid with at least n feasible nodes, thinned evenly to n (its chunks come once that
        grid is solved; a grid pass holds the asked-for ``fields`` of at most
        ``GRID_KEEP * n + batch`` feasible nodes).
    seed : int, optional
        Same seed and arguments, same points.
    cable_model, tension_method, statics
        As in :func:`cdpr.statics.inverse_kinematics` (defaults ``catenary``, ``lp``,
        ``decoupled``).
    fields : collection of str, optional
        The :class:`~cdpr.statics.IKResult` fields the chunks carry (``poses`` always);
        default all.
    progress : callable, optional
        ``progress(points_found, fraction_done)`` after every solved batch. To cancel, raise
        from it: the exception propagates to the caller (or stop iterating).
    batch : int
        Candidates per core call, at most.
    orientation_box : ((3,), (3,)) arrays, rad, optional
        A platform robot's (roll, pitch, yaw) between these bounds, drawn with the position
        (``uniform``, ``sobol``: one stream of 6-number poses); an angle whose bounds are equal
        is held, and ``grid`` takes only a box that holds every angle. Default: zero
        orientation (the poses are still 6 numbers for a platform robot).

    Yields
    ------
    SampleChunk

    Raises
    ------
    ValueError
        For a bad argument (naming it), and while iterating when the box holds too few
        feasible points: fewer than 1 in 1000 of at least 100,000 candidates, or no grid
        within the cap (the message says how many were tried).
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"`n` must be an integer >= 1, got {n!r}")
    check_choice("sampling", sampling, SAMPLINGS)
    if isinstance(batch, bool) or not isinstance(batch, int | np.integer) or batch < 1:
        raise ValueError(f"`batch` must be an integer >= 1, got {batch!r}")
    chosen = IKOptions.of(cable_model=cable_model, tension_method=tension_method, statics=statics)
    wanted = IK_FIELDS if fields is None else ("poses", *(f for f in fields if f != "poses"))
    for name in wanted:
        check_choice("fields", name, IK_FIELDS)
    low, high = resolve_box(robot, box)
    angles = resolve_orientation_box(robot, orientation_box)
    held = None if angles is None or np.any(angles[0] < angles[1]) else angles[0]
    if angles is not None and held is None and sampling == "grid":
        raise ValueError(
            "`orientation_box` varies an angle: `sampling` `grid` holds one orientation "
            "(give equal bounds), use `uniform` or `sobol`"
        )

    def solve(points: FloatArray) -> IKResult:
        return inverse_kinematics(robot, with_orientation(points, held), **chosen.keywords())

    sampler = _Sampler(solve, int(n), low, high, tuple(wanted), progress, int(batch))
    if sampling == "grid":
        return sampler.grid_chunks()
    if angles is not None and held is None:  # draw the angles with the position
        low, high = np.concatenate([low, angles[0]]), np.concatenate([high, angles[1]])
    return sampler.stream_chunks(_draw(sampling, low, high, seed))


def _draw(
    sampling: str, low: FloatArray, high: FloatArray, seed: int | None
) -> Callable[[int], FloatArray]:
    """``draw(count)``: the next ``count`` or more candidates of the seeded stream."""
    dimensions = low.shape[0]  # 3 (positions) or 6 (and angles)
    if sampling == "uniform":
        rng = np.random.default_rng(seed)
        return lambda count: rng.uniform(low, high, size=(count, dimensions))
    from scipy.stats import qmc  # scipy.stats: imported by the first Sobol draw only

    sobol = qmc.Sobol(d=dimensions, scramble=True, seed=seed)
    # Sobol points keep their balance in blocks of a power of two.
    return lambda count: qmc.scale(sobol.random(1 << math.ceil(math.log2(count))), low, high)


def _too_few(found: int, tried: int) -> ValueError:
    return ValueError(
        f"the sampling box holds too few feasible points for this robot and "
        f"method: {found} of {tried} candidates were feasible"
    )


@dataclass(frozen=True)
class _Sampler:
    solve: Solve
    n: int
    low: FloatArray
    high: FloatArray
    fields: tuple[str, ...]
    progress: Progress | None
    batch: int

    def report(self, found: int, fraction: float) -> None:
        if self.progress is not None:
            self.progress(found, fraction)

    def rows(self, result: IKResult, kept: np.ndarray) -> dict[str, np.ndarray]:
        return {name: getattr(result, name)[kept] for name in self.fields}

    def stream_chunks(self, draw: Callable[[int], FloatArray]) -> Iterator[SampleChunk]:
        """The first n feasible candidates of the stream."""
        n = self.n
        found = solved = 0
        batch = min(self.batch, max(64, math.ceil(1.3 * n)))
        while found < n:
            if solved >= MIN_TRIED and found < MIN_ACCEPTANCE * solved:
                raise _too_few(found, solved)
            result = self.solve(draw(batch))
            kept = np.flatnonzero(result.ok)[: n - found]
            before = solved
            solved += result.poses.shape[0]
            found += kept.size
            self.report(found, found / n)
            if kept.size:
                # Candidates looked at: up to the last one kept once the sample is full.
                candidates = before + int(kept[-1]) + 1 if found == n else solved
                yield SampleChunk(self.rows(result, kept), candidates=candidates, solved=solved)
            # Aim the next batch at what is still missing, at the acceptance seen so far.
            acceptance = max(found / solved, MIN_ACCEPTANCE)
            batch = min(self.batch, max(64, math.ceil(1.2 * (n - found) / acceptance)))

    def grid_chunks(self) -> Iterator[SampleChunk]:
        """A regular grid with at least n feasible nodes, its feasible nodes thinned evenly.

        The first grid has about n nodes; one with too few feasible nodes is followed by a
        finer one sized by the feasible fraction seen, one with more than :data:`GRID_KEEP`
        per point asked for (then abandoned: they would all be held) by a coarser one, never
        beyond ``grid.cap(n)`` nodes. Nodes are made and solved one batch at a time.
        """
        n = self.n
        extent = self.high - self.low
        limit = grid.cap(n)
        keep = GRID_KEEP * n + self.batch
        budget = float(n)
        coarse, fine = 0.0, math.inf  # budgets seen to give too few, too many feasible nodes
        solved = found = 0
        nodes = 1
        for _ in range(GRID_ATTEMPTS):
            shape, at_limit = grid.capped_shape(extent, budget, limit)
            nodes = math.prod(shape)
            held, found, solved_pass = self.grid_pass(shape, keep)
            solved += solved_pass
            if held is not None and found >= n:
                yield from self.thinned(held, found, solved)
                return
            if held is None:  # far more feasible nodes than needed: coarser
                fine = budget
                wanted = budget * GRID_MARGIN * n * solved_pass / (found * nodes)
            else:
                if found < MIN_ACCEPTANCE * nodes:
                    raise _too_few(found, solved)
                if at_limit:
                    raise _grid_too_large(found, nodes, limit, solved)
                coarse = budget
                # Refine so that the feasible fraction seen would give enough nodes (and more).
                wanted = budget * GRID_MARGIN * max(1.0, n / max(found, 1))
            if not coarse < wanted < fine:  # between two grids seen: halfway (geometrically)
                wanted = math.sqrt(coarse * fine)
            budget = min(wanted, float(limit))
        raise ValueError(
            f"no regular grid over the box with at least {n} feasible nodes was "
            f"found in {GRID_ATTEMPTS} attempts ({solved} nodes tried, {found} of "
            f"the last {nodes} feasible); use `sampling` `uniform` or `sobol`"
        )

    def grid_pass(
        self, shape: grid.Shape, keep: int
    ) -> tuple[list[dict[str, np.ndarray]] | None, int, int]:
        """Solve the grid's nodes batch by batch: (the fields of the feasible ones per batch,
        or None once more than ``keep`` are feasible; feasible count; nodes solved)."""
        values = grid.axes(self.low, self.high, shape)
        nodes = math.prod(shape)
        held: list[dict[str, np.ndarray]] = []
        found = 0
        for start in range(0, nodes, self.batch):
            stop = min(start + self.batch, nodes)
            result = self.solve(grid.nodes(values, shape, start, stop))
            feasible = np.flatnonzero(result.ok)
            found += feasible.size
            if found > keep:
                return None, found, stop
            held.append(self.rows(result, feasible))
            self.report(min(found, self.n), stop / nodes)
        return held, found, nodes

    def thinned(
        self, held: list[dict[str, np.ndarray]], found: int, solved: int
    ) -> Iterator[SampleChunk]:
        """n of the ``found`` feasible nodes spread evenly over them, one chunk per batch."""
        chosen = np.round(np.linspace(0, found - 1, self.n)).astype(np.int64)
        offset = 0
        for part in held:
            count = part["poses"].shape[0]
            lo, hi = np.searchsorted(chosen, [offset, offset + count])
            if hi > lo:
                rows = chosen[lo:hi] - offset
                yield SampleChunk(
                    {name: values[rows] for name, values in part.items()},
                    candidates=solved,
                    solved=solved,
                )
            offset += count


def _grid_too_large(found: int, nodes: int, limit: int, tried: int) -> ValueError:
    return ValueError(
        f"a grid over the sampling box would need more than {limit} nodes (the "
        f"cap: {grid.MAX_NODES_PER_POINT} per point asked for): only {found} of "
        f"the {nodes} nodes of the largest allowed grid are feasible for this "
        f"robot and method ({tried} nodes tried); use `sampling` `uniform` or "
        f"`sobol`, or a box where more poses are feasible"
    )
