"""The worker side of a trajectory batch: evaluate every path, store CSV and JSON."""

from __future__ import annotations

import io
import logging
import time
from collections.abc import Callable
from functools import partial
from typing import IO, Any, TypeVar

from sqlalchemy import func, insert, select, text
from sqlalchemy.orm import Session

from cdpr.robot import Robot
from service.db.tables import JobArtifact, iso, utc_now
from service.jobs.context import Commit, JobContext, JobFailed
from service.kit import storage
from service.kit.errors import ServiceError
from service.kit.security import Principal
from service.models import surrogates
from service.robots import repository as robots_repository
from service.trajectories import batch
from service.trajectories.service import evaluate_path

logger = logging.getLogger("service.trajectories")


def evaluate_batch(ctx: JobContext) -> Commit:
    request = batch.TrajectoryBatchRequest.model_validate(ctx.params["request"])
    robot_id = str(ctx.params["robot_id"])
    with ctx.db.read_session() as session:
        row = robots_repository.by_id(session, team_id=ctx.team_id, robot_id=robot_id)
        if row is None:
            raise JobFailed(f"robot revision {robot_id} no longer exists")
        robot = Robot.from_dict(row.config)
        surrogate = _surrogate(session, ctx, robot)
    paths = batch.build_paths(request, robot.n_cables)
    names = batch.names(request)
    total = sum(path.nodes.shape[0] for path in paths)
    done = 0
    summaries = []
    # Each path is written to the artifacts' files as soon as it is evaluated and then
    # dropped: memory holds one path's evaluation, not the batch's text (about 1 GB at the
    # node limit when both artifacts were built in memory; bench/trajectory.py --batch).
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
            "surrogate": ctx.params.get("surrogate"),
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


# Artifacts are copied from their files into the database this many bytes at a time.
STORE_CHUNK = 4 << 20


def store_artifact(
    session: Session,
    *,
    job_id: str,
    name: str,
    media_type: str,
    file: IO[bytes],
    chunk: int = STORE_CHUNK,
) -> int:
    """Insert one artifact row whose ``data`` is the rest of ``file``, copied ``chunk`` bytes at
    a time, in the session's transaction; its size.

    SQLite: the row is inserted with a zero blob of the file's size, then written through
    SQLite's incremental blob I/O. PostgreSQL: the row goes through ``COPY … FROM STDIN``
    with ``data`` as hex text, written chunk by chunk. Another database: one insert of the
    whole bytes. The worker's memory holds a chunk, never the artifact.
    """
    start = file.tell()
    size = file.seek(0, io.SEEK_END) - start
    file.seek(start)
    connection = session.connection()
    dialect = connection.dialect.name
    created = utc_now()
    if dialect == "sqlite":
        session.execute(
            insert(JobArtifact).values(
                job_id=job_id,
                name=name,
                media_type=media_type,
                data=func.zeroblob(size),
                created_at=created,
            )
        )
        rowid: int = session.execute(
            select(text("rowid"))
            .select_from(JobArtifact)
            .where(JobArtifact.job_id == job_id, JobArtifact.name == name)
        ).scalar_one()
        raw = connection.connection.driver_connection
        assert raw is not None
        with raw.blobopen("job_artifacts", "data", rowid) as blob:
            while data := file.read(chunk):
                blob.write(data)
    elif dialect == "postgresql":
        raw = connection.connection.driver_connection
        assert raw is not None
        fields = [_copy_text(job_id), _copy_text(name), _copy_text(media_type)]
        with (
            raw.cursor() as cursor,
            cursor.copy(
                "COPY job_artifacts (job_id, name, media_type, created_at, data) FROM STDIN"
            ) as copy,
        ):
            copy.write("\t".join([*fields, created.isoformat()]).encode() + b"\t\\\\x")
            while data := file.read(chunk):
                copy.write(data.hex().encode("ascii"))
            copy.write(b"\n")
    else:  # pragma: no cover - the service runs on SQLite or PostgreSQL
        session.add(
            JobArtifact(
                job_id=job_id,
                name=name,
                media_type=media_type,
                data=file.read(),
                created_at=created,
            )
        )
        session.flush()
    return size


def _copy_text(value: str) -> str:
    """A value in COPY's text format (backslash, tab and line ends escaped)."""
    return (
        value.replace("\\", "\\\\").replace("\t", "\\t").replace("\n", "\\n").replace("\r", "\\r")
    )


def _surrogate(session: Session, ctx: JobContext, robot: Robot) -> Any:
    """The version pinned at submission (an alias moved since does not change the batch)."""
    pinned = ctx.params.get("surrogate")
    if pinned is None:
        return None
    principal = Principal.system(ctx.team_id, scope="read")
    try:
        return surrogates.load(session, principal, f"{pinned['name']}/{pinned['version']}", robot)
    except ServiceError as error:
        raise JobFailed(error.detail) from None
