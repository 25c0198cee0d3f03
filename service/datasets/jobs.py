"""The ``dataset`` job: draw feasible points with the core's sampler and store the points with
their sag in the transaction that marks the job succeeded.

``cdpr.sampling.feasible_chunks`` does the sampling (one seeded stream of uniform or Sobol
candidates in batches, or regular grids made from node indices; see there): the job loads the
robot, gathers the chunks' points and sag, and splits them: for ``uniform`` and ``sobol`` the
first ``n_train`` are the training points, the rest the checking points; a grid is in axis
order, so its checking nodes are a seeded choice spread over it. The same request and seed
give byte-identical data. A box with too few feasible points fails the job with the core's
message.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.robot import Robot
from cdpr.sampling import Progress, feasible_chunks
from service.datasets import repository
from service.datasets.params import DatasetParams
from service.datasets.storage import Arrays, store
from service.db.tables import Dataset, RobotRevision
from service.jobs.context import Commit, JobContext, JobFailed


def generate(ctx: JobContext) -> Commit:
    """The handler of kind ``dataset``."""
    params = DatasetParams.from_stored(ctx.params)
    dataset_id = params.dataset_id
    with ctx.db.read_session() as session:
        dataset = repository.by_id(session, dataset_id)
        if dataset is None or dataset.team_id != ctx.team_id:
            raise JobFailed(f"dataset {dataset_id!r} no longer exists")
        robot_row = session.get(RobotRevision, dataset.robot_id)
        assert robot_row is not None  # robots.id is ON DELETE RESTRICT
        robot = Robot.from_dict(robot_row.config)
    n_train, n_check = params.n_train, params.n_check
    total = n_train + n_check

    def progress(done: int, fraction: float) -> None:
        ctx.progress(
            fraction=round(min(max(fraction, 0.0), 1.0), 6), points_done=done, points_total=total
        )

    progress(0, 0.0)
    arrays, sampling = sample_arrays(robot, params, progress)
    progress(total, 1.0)

    def commit(session: Session) -> dict[str, Any]:
        row = session.get(Dataset, dataset_id)
        if row is None:
            raise JobFailed(f"dataset {dataset_id!r} no longer exists")
        store(session, row, arrays, robot=robot, sampling=sampling)
        return {
            "dataset_id": dataset_id,
            "n_train": n_train,
            "n_check": n_check,
            "checksum": row.checksum,
            # The methods of its targets (`statics`: the request's or the robot revision's
            # default, resolved at submission).
            **params.model_dump(include={"cable_model", "tension_method", "statics"}),
        }

    return commit


def sample_arrays(
    robot: Robot, params: DatasetParams, progress: Progress
) -> tuple[Arrays, dict[str, Any]]:
    """The dataset's splits drawn by the core sampler for the spec ``params``, and the
    sampling summary (candidates solved, acceptance); JobFailed where the core refuses."""
    n_train, n_check = params.n_train, params.n_check
    total = n_train + n_check
    box = (params.workspace_box.min, params.workspace_box.max)
    angles = params.orientation_box
    points: list[np.ndarray] = []
    sags: list[np.ndarray] = []
    solved = 0
    try:
        for chunk in feasible_chunks(
            robot,
            total,
            box=box,
            sampling=params.sampling,
            seed=params.seed,
            cable_model=params.cable_model,
            tension_method=params.tension_method,
            statics=params.statics,
            fields=("sag_length",),
            progress=progress,
            orientation_box=None if angles is None else (angles.min, angles.max),
        ):
            points.append(chunk.points)
            sags.append(chunk.columns["sag_length"])
            solved = chunk.solved
    except ValueError as error:  # a box with too few feasible points (the spec was checked)
        raise JobFailed(str(error)) from None
    inputs, targets = np.concatenate(points), np.concatenate(sags)
    if params.sampling == "grid":
        is_check = np.zeros(total, dtype=bool)
        chosen = np.random.default_rng(params.seed).choice(total, size=n_check, replace=False)
        is_check[chosen] = True
        arrays = Arrays(
            X_train=inputs[~is_check],
            Y_train=targets[~is_check],
            X_check=inputs[is_check],
            Y_check=targets[is_check],
        )
    else:  # views, not copies
        arrays = Arrays(
            X_train=inputs[:n_train],
            Y_train=targets[:n_train],
            X_check=inputs[n_train:],
            Y_check=targets[n_train:],
        )
    return arrays, {"candidates": solved, "acceptance": round(total / max(solved, 1), 6)}
