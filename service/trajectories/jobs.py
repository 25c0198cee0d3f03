"""The worker side of a trajectory batch: evaluate every path, store CSV and JSON."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from functools import partial
from typing import Any, TypeVar

from sqlalchemy.orm import Session

from cdpr.robot import Robot
from service.db.tables import iso, utc_now
from service.jobs.context import Commit, JobContext, JobFailed
from service.kit import storage
from service.kit.errors import ServiceError
from service.kit.security import Principal
from service.models import surrogates
from service.robots import repository as robots_repository
from service.trajectories import batch
from service.trajectories.params import TrajectoryBatchParams
from service.trajectories.repository import store_artifact
from service.trajectories.service import evaluate_path

logger = logging.getLogger("service.trajectories")


def evaluate_batch(ctx: JobContext) -> Commit:
    params = TrajectoryBatchParams.from_stored(ctx.params)
    request = params.request
    robot_id = params.robot_id
    with ctx.db.read_session() as session:
        row = robots_repository.by_id(session, team_id=ctx.team_id, robot_id=robot_id)
        if row is None:
            raise JobFailed(f"robot revision {robot_id} no longer exists")
        robot = Robot.from_dict(row.config)
        surrogate = _surrogate(session, ctx.team_id, params, robot)
    paths = batch.build_paths(request, robot.n_cables, robot)
    names = batch.names(request)
    total = sum(path.nodes.shape[0] for path in paths)
    done = 0
    summaries = []
    # Each path is written to the artifacts' files as soon as it is evaluated and then
    # dropped: memory holds one path's evaluation, not the batch's text
    # (bench/trajectory.py --batch measures it).
    writer = _on_storage(
        ctx,
        0.0,
        lambda: batch.ArtifactWriter(
            robot_id, request, robot, directory=_as_text(batch.temp_dir(ctx.settings))
        ),
    )
    try:
        for index, path in enumerate(paths):
            ctx.check()
            result = evaluate_path(robot, batch.single(request, index), path, surrogate)
            _write(ctx, writer, done / total, partial(writer.add, index, names[index], result))
            summaries.append(
                {
                    "name": names[index],
                    "n_nodes": int(path.nodes.shape[0]),
                    "summary": result.summary,
                }
            )
            del result
            done += path.nodes.shape[0]
            ctx.progress(
                fraction=done / total,
                paths_done=index + 1,
                paths_total=len(paths),
                nodes_done=done,
                nodes_total=total,
            )
        files = _write(ctx, writer, 1.0, writer.finish)
    except BaseException:
        writer.close()
        raise

    def commit(session: Session) -> dict[str, Any]:
        for name, file in files.items():
            file.seek(0)
            store_artifact(
                session, job_id=ctx.job_id, name=name, media_type=batch.ARTIFACTS[name], file=file
            )
        return {
            "robot_id": robot_id,
            "paths": len(paths),
            "nodes": total,
            "surrogate": None if params.surrogate is None else params.surrogate.model_dump(),
            # The methods every path was solved with (`statics`: the request's, the
            # surrogate's or the robot revision's default, resolved at submission).
            **request.model_dump(include={"cable_model", "tension_method", "statics"}),
            "summaries": summaries,
            "artifacts": {name: f"/api/v1/jobs/{ctx.job_id}/artifacts/{name}" for name in files},
        }

    return commit


def _as_text(path: Any) -> str | None:
    return None if path is None else str(path)


# While the disk of the data directory is full, a batch tries to write again this often.
STORAGE_RETRY_SECONDS = 1.0
T = TypeVar("T")


def _on_storage(
    ctx: JobContext,
    fraction: float,
    action: Callable[[], T],
    undo: Callable[[], None] | None = None,
) -> T:
    """``action()``; while it fails because the storage is full, the job waits as a dataset's
    does (its progress `waiting_for_storage`, its heartbeat kept), undoing what the failed try
    left (``undo``) and trying again every second; after ``job_storage_wait_seconds`` it fails
    saying so (never "worker lost")."""
    started, deadline, reason = None, 0.0, ""
    while True:
        try:
            if started is not None and undo is not None:
                undo()
            value = action()
        except OSError as error:
            fault = storage.storage_fault(error)
            if fault is None:
                raise
            if started is None:
                wait = ctx.settings.job_storage_wait_seconds
                started, deadline, reason = utc_now(), time.monotonic() + wait, fault
                storage.faults.record(fault)
                logger.error(
                    "job %s: its results cannot be written: %s; waiting up to %g s for space",
                    ctx.job_id,
                    fault,
                    wait,
                )
            if time.monotonic() >= deadline:
                raise JobFailed(
                    f"the results could not be written: the storage stayed full for "
                    f"{ctx.settings.job_storage_wait_seconds:g} s ({reason}); nothing was "
                    "stored. Free space, then submit the job again"
                ) from None
            ctx.progress(
                stage="waiting_for_storage",
                reason=f"the results are written when space is back: {reason}",
                since=iso(started),
                fraction=fraction,
            )
            time.sleep(min(STORAGE_RETRY_SECONDS, max(0.0, deadline - time.monotonic())))
            continue
        if started is not None:
            logger.info("job %s: space is back, its results are written", ctx.job_id)
        return value


def _write(
    ctx: JobContext, writer: batch.ArtifactWriter, fraction: float, action: Callable[[], T]
) -> T:
    """``action()`` on the writer's files, undone and tried again while the disk is full."""
    mark = _on_storage(ctx, fraction, writer.mark)
    return _on_storage(ctx, fraction, action, lambda: writer.rewind(mark))


def _surrogate(session: Session, team_id: str, params: TrajectoryBatchParams, robot: Robot) -> Any:
    """The version pinned at submission (an alias moved since does not change the batch)."""
    pinned = params.surrogate
    if pinned is None:
        return None
    principal = Principal.system(team_id, scope="read")
    try:
        return surrogates.load(session, principal, f"{pinned.name}/{pinned.version}", robot)
    except ServiceError as error:
        raise JobFailed(error.detail) from None
