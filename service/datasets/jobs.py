"""The ``dataset`` job: draw feasible points, solve their inverse kinematics, and store the
points with their sag in the transaction that marks the job succeeded.

Candidates come from one seeded stream (uniform draws or one scrambled Sobol sequence) in
batches of at most :data:`BATCH` poses, each batch solved in one vectorised core call; the
feasible ones (status ``ok``) are kept in order until ``n_train + n_check`` are found: the first
``n_train`` are the training points, the rest the checking points. Infeasible candidates are
dropped, never stored. ``grid`` sampling solves regular grids of the box instead
(:mod:`service.datasets.grid`: a thin axis gets two nodes, at most ``grid.cap(total)`` nodes),
made batch by batch from node indices, never whole. Batch sizes and grids depend only on the
request and the counts seen so far, so the same request and seed give byte-identical data.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.stats import qmc
from sqlalchemy.orm import Session

from cdpr.robot import Robot
from cdpr.statics import IKResult, inverse_kinematics
from service.datasets import grid, repository
from service.datasets.service import Arrays, store
from service.db.models import Dataset, RobotRevision
from service.jobs.context import Commit, JobContext, JobFailed

BATCH = 65_536  # candidate poses per core call (a power of two, for Sobol's balance)
MIN_ACCEPTANCE = 1e-3  # give up on a box where fewer candidates than this are feasible ...
MIN_TRIED = 100_000  # ... once this many have been tried
GRID_ATTEMPTS = 12
GRID_KEEP = 4  # a grid pass holds at most this many feasible nodes per point asked for
GRID_MARGIN = 1.05**3  # a refined grid aims at this many times the nodes needed

Solve = Callable[[np.ndarray], IKResult]
Progress = Callable[[int, float], None]


def generate(ctx: JobContext) -> Commit:
    """The handler of kind ``dataset`` (params: ``dataset_id`` and the stored spec)."""
    params = ctx.params
    dataset_id = str(params["dataset_id"])
    with ctx.db.read_session() as session:
        dataset = repository.by_id(session, dataset_id)
        if dataset is None or dataset.team_id != ctx.team_id:
            raise JobFailed(f"dataset {dataset_id!r} no longer exists")
        robot_row = session.get(RobotRevision, dataset.robot_id)
        assert robot_row is not None  # robots.id is ON DELETE RESTRICT
        robot = Robot.from_dict(robot_row.config)
    n_train, n_check = int(params["n_train"]), int(params["n_check"])
    total = n_train + n_check
    low = np.asarray(params["workspace_box"]["min"], dtype=np.float64)
    high = np.asarray(params["workspace_box"]["max"], dtype=np.float64)

    def solve(points: np.ndarray) -> IKResult:
        return inverse_kinematics(robot, points, cable_model=params["cable_model"],
                                  tension_method=params["tension_method"],
                                  statics=params["statics"])

    def progress(done: int, fraction: float) -> None:
        ctx.progress(fraction=round(min(max(fraction, 0.0), 1.0), 6), points_done=done,
                     points_total=total)

    progress(0, 0.0)
    seed = int(params["seed"])
    if params["sampling"] == "grid":
        points, sag, tried = _grid(solve, total, low, high, progress)
        # A grid is in axis order: the checking nodes are a seeded choice spread over it.
        is_check = np.zeros(total, dtype=bool)
        is_check[np.random.default_rng(seed).choice(total, size=n_check, replace=False)] = True
    else:
        points, sag, tried = _stream(solve, total, low, high, params["sampling"], seed, progress)
        is_check = np.arange(total) >= n_train
    arrays = Arrays(X_train=points[~is_check], Y_train=sag[~is_check],
                    X_check=points[is_check], Y_check=sag[is_check])
    sampling = {"candidates": tried, "acceptance": round(total / max(tried, 1), 6)}
    progress(total, 1.0)

    def commit(session: Session) -> dict[str, Any]:
        row = session.get(Dataset, dataset_id)
        if row is None:
            raise JobFailed(f"dataset {dataset_id!r} no longer exists")
        store(session, row, arrays, robot=robot, sampling=sampling)
        return {"dataset_id": dataset_id, "n_train": n_train, "n_check": n_check,
                "checksum": row.checksum}

    return commit


def _too_few(found: int, tried: int) -> JobFailed:
    return JobFailed(f"the sampling box holds too few feasible points for this robot and "
                     f"method: {found} of {tried} candidates were feasible")


def _stream(solve: Solve, total: int, low: np.ndarray, high: np.ndarray, sampling: str,
            seed: int, progress: Progress) -> tuple[np.ndarray, np.ndarray, int]:
    """The first ``total`` feasible candidates of one seeded stream: (points, sag, tried)."""
    draw: Callable[[int], np.ndarray]
    if sampling == "uniform":
        rng = np.random.default_rng(seed)

        def draw(count: int) -> np.ndarray:
            return rng.uniform(low, high, size=(count, 3))
    else:
        sobol = qmc.Sobol(d=3, scramble=True, seed=seed)

        def draw(count: int) -> np.ndarray:
            # Sobol points keep their balance in blocks of a power of two.
            return qmc.scale(sobol.random(1 << math.ceil(math.log2(count))), low, high)

    points: list[np.ndarray] = []
    sags: list[np.ndarray] = []
    found = tried = 0
    batch = min(BATCH, max(64, math.ceil(1.3 * total)))
    while found < total:
        if tried >= MIN_TRIED and found < MIN_ACCEPTANCE * tried:
            raise _too_few(found, tried)
        result = solve(draw(batch))
        kept = np.flatnonzero(result.ok)[: total - found]
        tried += result.poses.shape[0]
        points.append(result.poses[kept])
        sags.append(result.sag_length[kept])
        found += kept.size
        progress(found, found / total)
        # Aim the next batch at what is still missing, at the acceptance seen so far.
        acceptance = max(found / tried, MIN_ACCEPTANCE)
        batch = min(BATCH, max(64, math.ceil(1.2 * (total - found) / acceptance)))
    return np.concatenate(points), np.concatenate(sags), tried


def _grid(solve: Solve, total: int, low: np.ndarray, high: np.ndarray,
          progress: Progress) -> tuple[np.ndarray, np.ndarray, int]:
    """A regular grid with at least ``total`` feasible nodes, its feasible nodes thinned evenly.

    The first grid has about ``total`` nodes; one with too few feasible nodes is followed by a
    finer one sized by the feasible fraction seen, one with more than :data:`GRID_KEEP` per
    point asked for (then abandoned: they would all be held) by a coarser one, never beyond
    ``grid.cap(total)`` nodes. Nodes are made and solved one batch at a time.
    """
    extent = high - low
    limit = grid.cap(total)
    keep = GRID_KEEP * total + BATCH
    budget = float(total)
    coarse, fine = 0.0, math.inf  # budgets seen to give too few, too many feasible nodes
    tried = found = 0
    nodes = 1
    for _ in range(GRID_ATTEMPTS):
        shape, at_limit = grid.capped_shape(extent, budget, limit)
        nodes = math.prod(shape)
        kept, found, solved = _grid_pass(solve, shape, low, high, total, keep, progress)
        tried += solved
        if kept is not None and found >= total:
            chosen = np.round(np.linspace(0, found - 1, total)).astype(np.int64)
            return (np.concatenate(kept[0])[chosen], np.concatenate(kept[1])[chosen], tried)
        if kept is None:  # far more feasible nodes than needed: coarser
            fine = budget
            wanted = budget * GRID_MARGIN * total * solved / (found * nodes)
        else:
            if found < MIN_ACCEPTANCE * nodes:
                raise _too_few(found, tried)
            if at_limit:
                raise _grid_too_large(found, nodes, limit, tried)
            coarse = budget
            # Refine so that the feasible fraction seen would give enough nodes (and some more).
            wanted = budget * GRID_MARGIN * max(1.0, total / max(found, 1))
        if not coarse < wanted < fine:  # between two grids seen: halfway (geometrically)
            wanted = math.sqrt(coarse * fine)
        budget = min(wanted, float(limit))
    raise JobFailed(f"no regular grid over the box with at least {total} feasible nodes was "
                    f"found in {GRID_ATTEMPTS} attempts ({tried} nodes tried, {found} of the "
                    f"last {nodes} feasible); use `sampling` `uniform` or `sobol`")


def _grid_pass(solve: Solve, shape: grid.Shape, low: np.ndarray, high: np.ndarray, total: int,
               keep: int, progress: Progress
               ) -> tuple[tuple[list[np.ndarray], list[np.ndarray]] | None, int, int]:
    """Solve the grid's nodes batch by batch: ((points, sags) of the feasible ones, or None
    once more than ``keep`` are feasible; feasible count; nodes solved)."""
    values = grid.axes(low, high, shape)
    nodes = math.prod(shape)
    points: list[np.ndarray] = []
    sags: list[np.ndarray] = []
    found = 0
    for start in range(0, nodes, BATCH):
        stop = min(start + BATCH, nodes)
        result = solve(grid.nodes(values, shape, start, stop))
        found += int(result.ok.sum())
        if found > keep:
            return None, found, stop
        points.append(result.poses[result.ok])
        sags.append(result.sag_length[result.ok])
        progress(min(found, total), stop / nodes)
    return (points, sags), found, nodes


def _grid_too_large(found: int, nodes: int, limit: int, tried: int) -> JobFailed:
    return JobFailed(f"a grid over the sampling box would need more than {limit} nodes (the "
                     f"cap: {grid.MAX_NODES_PER_POINT} per point asked for): only {found} of "
                     f"the {nodes} nodes of the largest allowed grid are feasible for this "
                     f"robot and method ({tried} nodes tried); use `sampling` `uniform` or "
                     f"`sobol`, or a box where more poses are feasible")
